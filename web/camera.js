// The phone camera page (seed §9.3): a live preview, a live channel to the server, and on each
// capture request one frame grabbed from the preview and POSTed as JPEG to /api/camera/frame.
// A photo can also be uploaded by hand. Browsers give the live camera only to secure pages
// (https or localhost): elsewhere the page asks the user to take the photo with the upload button.

import { connectEvents, post, setToken, token } from "./api.js";

const JPEG_QUALITY = 0.92;
const LOG_KEPT = 6;
const IDEAL_WIDTH = 1920; // px asked of the camera; the vision stage rectifies any size
const $ = (id) => document.getElementById(id);

let stream = null;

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
    $("video-state").textContent =
      "no live camera on this page (it needs https or localhost): use “upload a photo”";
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
  try {
    const answer = await post("/api/camera/frame", blob);
    log(`sent ${(blob.size / 1024).toFixed(0)} kB (${why}): ${answer.used_for}`);
    $("camera-state").textContent = `last photo sent: ${answer.used_for}`;
    document.body.dataset.sent = String(Number(document.body.dataset.sent || 0) + 1);
  } catch (err) {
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

function start() {
  startVideo();
  connectEvents("camera", (event) => {
    if (event.type === "capture") onCapture(event);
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
