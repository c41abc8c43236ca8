// The dashboard: one status snapshot on load (the stream's `hello`), then live events.
// Each event type updates its widget; nothing reloads.

import "./table.js";
import "./chart.js";
import "./timeline.js";
import { connectEvents, post, setToken, token } from "./api.js";
import { POWER_NAMES } from "./balls.js";

const ERRORS_SHOWN = 8;
const $ = (id) => document.getElementById(id);

const state = { status: null, errors: [], plan: null, sweep: null };

function deg(rad) {
  return `${((rad * 180) / Math.PI).toFixed(2)}°`;
}

function setPill(id, up, text) {
  const pill = $(id);
  pill.classList.toggle("up", !!up);
  pill.classList.toggle("down", !up);
  if (text) pill.title = text;
}

function showLinks(links) {
  if (!links) return;
  const mcu = links.mcu || {};
  setPill("link-mcu", mcu.connected, mcu.error || mcu.url);
  const cam = links.camera || {};
  setPill("link-camera", cam.connected, `${cam.kind} camera, ${cam.pages || 0} page(s)`);
}

function showPlanner(planner) {
  if (!planner) return;
  const pill = $("link-planner");
  setPill("link-planner", planner.state === "ready", planner.error || planner.state);
  pill.textContent = planner.state === "ready" ? "planner" : `planner: ${planner.state}`;
}

function showPlan(plan) {
  state.plan = plan;
  const table = $("table");
  table.setPlan(plan);
  const shot = plan && plan.shot;
  $("shot-angle").textContent = shot ? deg(shot.angle) : "–";
  $("shot-power").textContent = shot ? `${shot.power} (${POWER_NAMES[shot.power]})` : "–";
  $("shot-position").textContent = shot
    ? `(${shot.x.toFixed(3)}, ${shot.y.toFixed(3)}) m` : "–";
  $("shot-success").textContent = plan ? `${(100 * plan.success_probability).toFixed(0)} %` : "–";
  $("shot-score").textContent = plan && plan.score !== null ? plan.score.toFixed(2) : "–";
  $("shot-message").textContent = plan ? [plan.message, plan.hint].filter(Boolean).join(" — ")
    : "";
  const alts = $("alternatives");
  alts.innerHTML = "";
  for (const alt of (plan && plan.alternatives) || []) {
    const li = document.createElement("li");
    li.textContent = `${deg(alt.shot.angle)} · power ${alt.shot.power} · ` +
      `${(100 * alt.success_probability).toFixed(0)} % · score ${alt.score.toFixed(2)}`;
    alts.appendChild(li);
  }
  const t = plan && plan.timings;
  $("plan-timings").textContent = t
    ? "planner: " + Object.entries(t).map(([k, v]) => `${k} ${(v * 1000).toFixed(0)} ms`)
      .join(" · ") : "";
  $("table-caption").textContent = plan ? `planned for ${plan.group || "open"}` : "";
  showSweep((plan && plan.sweep) || null);
}

function showSweep(sweep) {
  state.sweep = sweep;
  $("chart").setData(state.sweep, state.plan && state.plan.shot);
}

function showPhoto(url, detection, live = true) {
  if (!url) return;
  const img = $("photo");
  img.src = url;
  img.hidden = false;
  const warnings = (detection && detection.warnings) || [];
  const found = detection && detection.balls ? detection.balls.filter(Boolean).length : 0;
  $("photo-caption").textContent = `${found} balls found` +
    (warnings.length ? ` · ${warnings.join("; ")}` : "");
  // A new photo is the table as it is now: the last plan is drawn faded until the next one.
  if (live && detection && detection.balls) $("table").setBalls(detection.balls);
}

function showErrors() {
  const list = $("errors");
  list.innerHTML = "";
  if (!state.errors.length) {
    list.innerHTML = '<li class="muted">none</li>';
    return;
  }
  for (const e of state.errors.slice(-ERRORS_SHOWN).reverse()) {
    const li = document.createElement("li");
    li.className = "error";
    const what = document.createElement("strong");
    what.textContent = `${e.stage || ""} ${e.error || ""}: ${e.detail}`;
    li.appendChild(what);
    if (e.hint) {
      const hint = document.createElement("p");
      hint.className = "hint";
      hint.textContent = `hint: ${e.hint}`;
      li.appendChild(hint);
    }
    list.appendChild(li);
  }
}

function addError(e) {
  state.errors.push(e);
  showErrors();
}

function showRobot(robot, virtual) {
  for (const b of document.querySelectorAll("[data-button]")) b.disabled = !virtual;
  $("robot-state").textContent = virtual
    ? (robot ? `machine: ${robot.state || ""}` : "")
    : "real board: use the machine's buttons";
}

function showGame(game) {
  if (!game) return;
  const parts = [`group ${game.group}`];
  if (game.shots !== undefined) parts.push(`${game.shots} shots`);
  if (game.racks !== undefined) parts.push(`rack ${game.racks}`);
  if (game.last) parts.push(game.last);
  $("game-state").textContent = parts.join(" · ");
}

function hello(status) {
  state.status = status;
  $("table").setGeometry(status.table);
  showLinks(status.links);
  showPlanner(status.planner);
  showRobot(status.robot, status.virtual);
  showGame(status.game);
  state.errors = status.errors || [];
  showErrors();
  if (status.robot && status.robot.balls) $("table").setBalls(status.robot.balls);
  if (status.last_plan) showPlan(status.last_plan);
  if (status.timeline) $("timeline").setTimeline(status.timeline);
  if (status.photo) showPhoto(status.photo, status.last_detection, false);
  $("token-form").hidden = !(status.auth && !token());
}

const HANDLERS = {
  hello: (e) => hello(e.status),
  timeline: (e) => $("timeline").setTimeline(e.timeline),
  plan: (e) => showPlan(e.plan),
  photo: (e) => showPhoto(e.url, e.detection),
  error: (e) => addError(e),
  planner: (e) => showPlanner({ state: e.state, error: e.detail }),
  link: (e) => {
    if (state.status) refreshLinks();
  },
  robot: (e) => showMachineEvent(e),
  table: (e) => {
    $("table").setBalls(e.balls);
    $("table-caption").textContent = e.detail || "the virtual table after the shot";
    if (e.game) showGame(e.game);
  },
};

// Hints for the µC's own errors (firmware.controller codes).
const MCU_HINTS = {
  no_receipt: "the PC did not answer the shot request: check the serial link and the server",
  no_shot: "no shot came from the PC in time: see the errors above; press take shot again",
  bad_shot: "the shot was not executed; the planner or the link is at fault: see the log",
  homing_failed: "check the home sensors and that nothing blocks the gantry; press move",
  link_failed: "the machine's serial port failed: restart the server",
};

function showMachineEvent(e) {
  const line = $("robot-state");
  if (e.event === "position" || e.event === "cancel") {
    $("table").setGantry(e);
  } else if (e.event === "state") {
    line.textContent = `machine: ${e.state}${e.reason ? ` (${e.reason})` : ""}`;
  } else if (e.event === "shot_executed") {
    line.textContent = `machine: struck at ${deg(e.angle)}, power ${e.power}`;
  } else if (e.event === "shot_ignored") {
    line.textContent = `machine: shot ignored (${e.reason})`;
  } else if (e.event === "error") {
    addError({ stage: "µC", error: e.code, detail: e.detail,
               hint: MCU_HINTS[e.code] || "see the machine's error lamp" });
  } else if (e.event === "game_over") {
    line.textContent = e.detail;
  }
}

let linkTimer = null;
function refreshLinks() {
  // Link changes come in bursts (retries); fetch the link status once per burst.
  if (linkTimer) return;
  linkTimer = setTimeout(async () => {
    linkTimer = null;
    const r = await fetch("/api/status");
    if (r.ok) showLinks((await r.json()).links);
  }, 200);
}

async function press(button) {
  try {
    await post(`/api/robot/${button}`);
  } catch (err) {
    addError({ stage: "robot", error: err.body?.error, detail: err.message, hint: err.body?.hint });
    if (err.status === 401) $("token-form").hidden = false;
  }
}

function start() {
  for (const b of document.querySelectorAll("[data-button]")) {
    b.addEventListener("click", () => press(b.dataset.button));
  }
  $("token-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    setToken($("token-input").value);
    $("token-form").hidden = true;
  });
  connectEvents("dashboard", (event) => {
    const handler = HANDLERS[event.type];
    if (handler) handler(event);
  }, (up) => setPill("link-events", up, up ? "live" : "reconnecting"));
  document.body.dataset.ready = "1";
}

start();
