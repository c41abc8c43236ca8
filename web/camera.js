// The phone camera page (seed §9.3): a live preview, a live channel to the server, and on each
// capture request one frame grabbed from the preview and POSTed as JPEG to /api/camera/frame.
// A photo can also be uploaded by hand. Browsers give the live camera only to secure pages
// (https or localhost): elsewhere the page asks the user to take the photo with the upload button.
// After each photo the page follows it on the event stream and says what became of it: planned,
// sent to the robot, or not planned and why (vision could not read it, no shot found).

// In a game with ball in hand for the robot, the page draws the spot to put the cue ball on.

import { connectEvents, post, setToken, token } from "./api.js";
import { keepPlaceSpot } from "./place.js";
import "./table.js";

const JPEG_QUALITY = 0.92;
const LOG_KEPT = 6;
const IDEAL_WIDTH = 1920; // px asked of the camera; the vision stage rectifies any size
const $ = (id) => document.getElementById(id);

let stream = null;
let following = false; // a photo was sent whose run has not ended yet

const USED_FOR = {
  capture: "sent: it answers the robot's shot request — vision and planning next…",
  plan: "sent: vision and planning next…",
  stored: "kept on disk only: a shot request is in hand and did not ask for it",
};

const OUTCOMES = {
  sent: "planned, and the shot went to the robot",
  planned: "planned: the shot is on the dashboard",
  no_shot: "read, but no shot worth taking was found (see the dashboard)",
};

function log(text, isError = false) {
  const list = $("camera-log");
  const li = document.createElement("li");
  li.textContent = `${new Date().toLocaleTimeString()} ${text}`;
  if (isError) li.className = "error";
  list.prepend(li);
  while (list.children.length > LOG_KEPT) list.lastChild.remove();
}

async function startVideo() {
  if (!navigator.mediaDevices || !navigator.mediaDevices.getUserMedia) {
    $("video-state").textContent = window.isSecureContext
      ? "this browser gives the page no camera: use “upload a photo”"
      : "no live camera over plain http: start the server with “poolbot serve --https” and " +
        `open https://${location.host}/camera (or use “upload a photo”)`;
    return;
  }
  try {
    stream = await navigator.mediaDevices.getUserMedia({
      video: { facingMode: "environment", width: { ideal: IDEAL_WIDTH } }, audio: false,
    });
    $("preview").srcObject = stream;
    await $("preview").play().catch(() => {});
    $("link-video").className = "pill up";
    $("video-state").textContent = "live preview";
    $("btn-send").disabled = false;
  } catch (err) {
    $("video-state").textContent = `camera unavailable: ${err.message}`;
  }
}

function grabFrame() {
  const video = $("preview");
  if (!stream || !video.videoWidth) return Promise.resolve(null);
  const canvas = document.createElement("canvas");
  canvas.width = video.videoWidth;
  canvas.height = video.videoHeight;
  canvas.getContext("2d").drawImage(video, 0, 0);
  return new Promise((resolve) => canvas.toBlob(resolve, "image/jpeg", JPEG_QUALITY));
}

async function send(blob, why) {
  const state = $("camera-state");
  following = true; // from now: its run may end before the answer arrives
  state.dataset.outcome = "pending";
  state.textContent = "sending the photo…";
  try {
    const answer = await post("/api/camera/frame", blob);
    log(`sent ${(blob.size / 1024).toFixed(0)} kB (${why}): ${answer.used_for}`);
    if (answer.used_for === "stored") {
      following = false;
      state.dataset.outcome = "stored";
      state.textContent = `last photo ${USED_FOR.stored}`;
    } else if (following) {
      state.textContent = `last photo ${USED_FOR[answer.used_for] || answer.used_for}`;
    }
    document.body.dataset.sent = String(Number(document.body.dataset.sent || 0) + 1);
  } catch (err) {
    following = false;
    state.dataset.outcome = "refused";
    state.textContent = `last photo refused: ${err.message}`;
    log(`${err.message}${err.body && err.body.hint ? " — " + err.body.hint : ""}`, true);
    if (err.status === 401) $("token-form").hidden = false;
  }
}

async function onCapture(event) {
  const blob = await grabFrame();
  if (blob) {
    await send(blob, `capture request ${event.request}`);
  } else {
    $("camera-state").textContent = "the server asks for a photo: use “upload a photo”";
    if (navigator.vibrate) navigator.vibrate(300);
  }
}

// What became of the photo sent last: the end of its run, or the error that ended it.
function follow(event) {
  if (!following) return;
  const state = $("camera-state");
  if (event.type === "error") {
    following = false;
    state.textContent = `last photo not planned: ${event.stage} — ${event.detail}` +
      (event.hint ? ` (${event.hint})` : "");
    state.dataset.outcome = "error";
    log(`not planned: ${event.detail}`, true);
  } else if (event.type === "timeline" && event.timeline.outcome !== "running") {
    following = false;
    if (event.timeline.outcome in OUTCOMES) {
      state.textContent = `last photo ${OUTCOMES[event.timeline.outcome]}`;
      state.dataset.outcome = event.timeline.outcome;
    }
  }
}

// Ball in hand for the robot: the spot on a drawing of the table (the game's "place").
const placing = { place: null, redraw: () => {} };

function showGame(match) {
  if (!match) return;
  placing.place = match.place || null;
  $("place-card").hidden = !placing.place;
  $("place-text").textContent = placing.place
    ? `ball in hand: put the cue ball on the ringed spot (${placing.place[0].toFixed(3)}, `
      + `${placing.place[1].toFixed(3)}) m, then press take shot` : "";
  placing.redraw();
}

function onGameEvent(event) {
  const table = $("place-table");
  if (event.type === "hello") {
    if (event.status.table) table.setGeometry(event.status.table);
    if (event.status.robot && event.status.robot.balls) table.setBalls(event.status.robot.balls);
    showGame(event.status.match);
  } else if (event.type === "game") {
    showGame(event.game);
  } else if (event.type === "table" && event.balls) {
    table.setBalls(event.balls);
  } else if (event.type === "photo" && event.detection && event.detection.balls) {
    table.setBalls(event.detection.balls);
  }
}

function start() {
  placing.redraw = keepPlaceSpot($("place-table"), () => placing.place);
  startVideo();
  $("btn-send").disabled = true; // until there is a live preview to grab from
  connectEvents("camera", (event) => {
    if (event.type === "capture") onCapture(event);
    follow(event);
    onGameEvent(event);
    if (event.type === "hello") $("token-form").hidden = !(event.status.auth && !token());
  }, (up) => { $("link-events").className = `pill ${up ? "up" : "down"}`; });
  $("btn-send").addEventListener("click", async () => {
    const blob = await grabFrame();
    if (blob) send(blob, "by hand");
    else log("no live frame: use “upload a photo”", true);
  });
  $("file").addEventListener("change", () => {
    const file = $("file").files[0];
    if (file) send(file, "upload");
    $("file").value = "";
  });
  $("token-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    setToken($("token-input").value);
    $("token-form").hidden = true;
  });
  document.body.dataset.ready = "1";
}

start();
