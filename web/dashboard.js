// The dashboard: one status snapshot on load (the stream's `hello`), then live events.
// Each event type updates its widget; nothing reloads. What it keeps straight:
// - the robot's shot (plans of the machine's own runs) apart from plans other clients ask for
//   through /api/plan, which are only mentioned;
// - the shot in hand, its predicted outcome beside the actual one once the table comes back,
//   and a history of this session's shots, each replayable from its predicted paths;
// - what the machine is doing now, and the way out of every state it can be stuck in;
// - errors with their time, cleared by the user (the clearing survives a reload).

import "./table.js";
import "./chart.js";
import "./timeline.js";
import { connectEvents, getJSON, post, setToken, token } from "./api.js";
import { POWER_NAMES } from "./balls.js";
import { onConfirm, onCorrection, showCorrection } from "./correct.js";

const ERRORS_SHOWN = 8;
const HISTORY_SHOWN = 20;
const CLEARED_KEY = "poolbot-errors-cleared";
const $ = (id) => document.getElementById(id);

const state = {
  status: null, live: false, errors: [], plan: null, planRun: null, sweep: null,
  robotState: null, timeline: null, planner: null, lastMcuError: null, notice: null,
  pending: null, // the robot's plan whose shot the machine has struck, until the table is back
  history: [], // {run, time, plan, actual}
  selected: null, // the history entry shown in "predicted vs actual"
};

const deg = (rad) => `${((rad * 180) / Math.PI).toFixed(1)}°`;
const pct = (v) => `${Math.round(100 * v)} %`;
const clock = (t) => new Date(t * 1000).toLocaleTimeString([], { hour12: false });

function pots(list) {
  return list && list.length ? list.map(([b, p]) => `${b} in pocket ${p}`).join(", ")
    : "nothing";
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
  // A board that let a shot time out is "silent" though its port is open; noise is a warning.
  setPill("link-mcu", mcu.connected && !mcu.silent, mcu.error || mcu.warning || mcu.url);
  $("link-mcu").textContent = mcu.silent ? "µC: silent" : mcu.noisy ? "µC: noisy link" : "µC";
  const cam = links.camera || {};
  setPill("link-camera", cam.connected, `${cam.kind} camera, ${cam.pages || 0} page(s)`);
  if (state.status) state.status.links = links;
  showNow();
}

function showPlanner(planner) {
  if (!planner) return;
  state.planner = planner;
  const pill = $("link-planner");
  setPill("link-planner", planner.state === "ready", planner.error || planner.state);
  pill.textContent = planner.state === "ready" ? "planner" : `planner: ${planner.state}`;
  showNow();
}

// -- the plan ---------------------------------------------------------------------------------
const scoring = () => (state.status && state.status.scoring) || { pot: 1, foul: -1,
  scratch: -1.5, position: 2, win: 10, loss: -10, practice: false };

// What a shot is, in words, and its one figure: a pot's success, a position shot's next pot.
function kindOf(shot) {
  if (shot.intent === "safety" && scoring().practice) {
    return { text: "position shot: pots nothing as aimed, leaves the cue ball for the next pot",
             label: "next pot", value: shot.position_value };
  }
  if (shot.intent === "safety") {
    return { text: "safety: pots nothing as aimed, leaves the opponent little",
             label: "opponent's chance", value: shot.opponent_value };
  }
  const potted = shot.predicted && shot.predicted.pocketed;
  // The planner rates a pot over noisy strokes; the one stroke exactly as aimed may miss.
  const text = potted && potted.length ? `pot attempt: ${pots(potted)}`
    : `pot attempt: pots nothing exactly as aimed, ${pct(shot.success_probability || 0)} of ` +
      "strokes with the robot's noise pot";
  return { text, label: "success", value: shot.success_probability };
}

function scoreScale() {
  const w = scoring();
  return `score scale: ${w.pot > 0 ? "+" : ""}${w.pot} a ball potted · ${w.foul} a foul · ` +
    `${w.scratch} a scratch · +${w.position} × the next-pot chance it leaves · ` +
    `±${w.win} winning or losing on the eight`;
}

function isRobots(run) {
  return !run || !run.endsWith("-api");
}

function showPlan(plan, run) {
  // A plan was made, so the planner is compiled, though it was not warmed at start (--no-warm).
  if (plan && state.planner && state.planner.state === "cold") showPlanner({ state: "ready" });
  if (!isRobots(run)) {
    const note = $("other-plan");
    note.hidden = false;
    note.textContent = `another client asked for a plan (run ${run}, ${clock(Date.now() / 1000)}):` +
      ` ${plan.message || "no shot"} — the robot's shot above is unchanged`;
    return;
  }
  state.plan = plan;
  state.planRun = run || null;
  $("table").setPlan(plan);
  const shot = plan && plan.shot;
  $("shot-run").textContent = run ? `· run ${run}` : "";
  if (!shot) {
    $("shot-kind").textContent = plan ? "no shot worth taking" : "–";
    for (const id of ["shot-angle", "shot-power", "shot-position", "shot-success", "shot-score"]) {
      $(id).textContent = "–";
    }
  } else {
    const kind = kindOf(plan);
    $("shot-kind").textContent = kind.text;
    $("shot-angle").textContent = deg(shot.angle);
    $("shot-position").textContent = `(${shot.x.toFixed(3)}, ${shot.y.toFixed(3)}) m`;
    $("shot-power").textContent = `${shot.power} (${POWER_NAMES[shot.power]})`;
    $("shot-success-label").textContent = kind.label;
    $("shot-success").textContent = kind.value === undefined ? "–" : pct(kind.value);
    $("shot-score").textContent = plan.score !== null ? plan.score.toFixed(2) : "–";
  }
  $("score-scale").textContent = scoreScale();
  $("shot-message").textContent = plan ? [plan.message, plan.hint].filter(Boolean).join(" — ")
    : "";
  showAlternatives(plan);
  const t = plan && plan.timings;
  $("plan-timings").textContent = t
    ? "planner: " + Object.entries(t).map(([k, v]) => `${k} ${(v * 1000).toFixed(0)} ms`)
      .join(" · ") : "";
  $("table-caption").textContent = plan
    ? `the table it planned from (group ${plan.group || "open"})` : $("table-caption").textContent;
  $("btn-replay").disabled = !(plan && plan.paths);
  showSweep((plan && plan.sweep) || null);
  if (plan && plan.shot) showPredicted({ plan, actual: null });
}

function showAlternatives(plan) {
  const list = $("alternatives");
  list.innerHTML = "";
  const alts = [...((plan && plan.alternatives) || [])].sort((a, b) => b.score - a.score);
  if (!alts.length) {
    list.innerHTML = `<li class="muted">${plan ? "none" : "no plan yet"}</li>`;
    return;
  }
  for (const alt of alts) {
    const li = document.createElement("li");
    const b = document.createElement("button");
    b.className = "alt";
    const kind = kindOf(alt);
    b.innerHTML = `<strong>${alt.score.toFixed(2)}</strong> · ${kind.text} · ` +
      `${deg(alt.shot.angle)}, power ${alt.shot.power} · ${kind.label} ${pct(kind.value || 0)}`;
    b.addEventListener("click", () => {
      const on = b.classList.toggle("selected");
      for (const other of list.querySelectorAll(".alt")) if (other !== b) other.classList.remove("selected");
      $("table").showAlternative(on ? alt : null);
      $("table-caption").textContent = on ? `runner-up drawn (score ${alt.score.toFixed(2)}); ` +
        "click it again for the chosen shot" : "the chosen shot";
    });
    li.appendChild(b);
    list.appendChild(li);
  }
}

function showSweep(sweep) {
  state.sweep = sweep;
  $("chart").setData(sweep, state.plan);
}

// -- predicted vs actual, history, replay ----------------------------------------------------
function showPredicted(entry) {
  state.selected = entry;
  const p = entry.plan.predicted || {};
  const a = entry.actual;
  $("pred-first").textContent = p.first_contact === null || p.first_contact === undefined
    ? "no ball" : `ball ${p.first_contact}`;
  $("pred-pots").textContent = pots(p.pocketed);
  $("pred-foul").textContent = p.first_contact === null ? "yes (nothing hit)"
    : p.scratch ? "yes (scratch)" : "no";
  $("act-first").textContent = a ? (a.first_contact !== undefined && a.first_contact !== null
    ? `ball ${a.first_contact}` : "not reported") : "–";
  $("act-pots").textContent = a ? (a.pocketed.length ? a.pocketed.join(", ") : "nothing") : "–";
  $("act-foul").textContent = a ? (a.foul ? "yes" : "no") : "–";
  const predicted = new Set((p.pocketed || []).map(([b]) => b));
  const actual = new Set(a ? a.pocketed : []);
  const same = a && predicted.size === actual.size && [...predicted].every((b) => actual.has(b));
  $("outcome").dataset.match = a ? (same ? "yes" : "no") : "";
  $("btn-replay-predicted").disabled = !entry.plan.paths;
  $("btn-replay-actual").disabled = !(a && a.paths);
  $("outcome-note").textContent = !a ? "not played yet: the actual outcome follows the shot"
    : same ? "the table did what the planner predicted"
      : "the table did not do what the planner predicted (noise in the stroke or a misread table)";
}

function addHistory(entry) {
  state.history.push(entry);
  const list = $("history");
  list.innerHTML = "";
  for (const e of state.history.slice(-HISTORY_SHOWN).reverse()) {
    const li = document.createElement("li");
    const b = document.createElement("button");
    b.className = "hist";
    const predicted = pots(e.plan.predicted && e.plan.predicted.pocketed);
    const actual = e.actual.pocketed.length ? e.actual.pocketed.join(", ") : "nothing";
    b.textContent = `${clock(e.time)} · ${kindOf(e.plan).label === "success" ? "pot" :
      "position"} · predicted ${predicted} · actual ${actual}${e.actual.foul ? " · foul" : ""}`;
    b.addEventListener("click", () => {
      showPredicted(e);
      replay(e.plan);
    });
    li.appendChild(b);
    list.appendChild(li);
  }
}

// Replay `plan`'s shot on the table: along its predicted paths, or (`actual`, from a history
// entry) along the paths the virtual robot's stroke really took, from the table it was played on.
function replay(plan, actual = null) {
  plan = plan || (state.selected && state.selected.plan) || state.plan;
  const paths = actual ? actual.paths : plan && plan.paths;
  if (!plan || !paths) return;
  const table = $("table");
  const before = table.plan;
  const buttons = ["btn-replay", "btn-replay-predicted", "btn-replay-actual"].map($);
  const enabled = buttons.map((b) => !b.disabled);
  table.setPlan(plan);
  for (const b of buttons) b.disabled = true;
  $("table-caption").textContent = actual ? "replaying the shot as it was really played"
    : "replaying the shot as the planner predicted it";
  table.replay((actual && actual.before) || plan.balls, paths, () => {
    buttons.forEach((b, i) => { b.disabled = !enabled[i]; });
    if (before && before !== plan) table.setPlan(before);
    $("table-caption").textContent = "the table now";
  });
}

// -- the photo --------------------------------------------------------------------------------
function showPhoto(url, detection, live = true) {
  if (!url) return;
  const img = $("photo");
  img.src = url;
  img.hidden = false;
  const list = $("detected");
  list.innerHTML = "";
  const balls = (detection && detection.balls) || [];
  const conf = (detection && detection.confidence) || [];
  const low = (detection && detection.low_confidence) ?? 0.3;
  const doubtful = [];
  const missing = [];
  balls.forEach((b, id) => {
    if (!b) { missing.push(id); return; }
    const li = document.createElement("li");
    const c = conf[id];
    const isLow = c !== null && c !== undefined && c < low;
    if (isLow) doubtful.push(id);
    li.className = isLow ? "chip low" : "chip";
    li.textContent = `${id}${c !== null && c !== undefined ? ` ${c.toFixed(2)}` : ""}` +
      (isLow ? " ?" : "");
    li.title = isLow ? "identified with low confidence: check this ball's number" : "";
    list.appendChild(li);
  });
  const warnings = (detection && detection.warnings) || [];
  const found = balls.filter(Boolean).length;
  $("photo-caption").textContent = detection && detection.balls
    ? `${found} balls found` + (missing.length ? ` · not seen: ${missing.join(", ")}` : "") +
      (doubtful.length ? ` · low confidence: ${doubtful.join(", ")} (ringed on the table)` : "") +
      (warnings.length ? ` · ${warnings.join("; ")}` : "")
    : "the camera's photo: vision could not read a table state from it (see the errors)";
  $("table").setLowConfidence(doubtful);
  showCorrection(detection, detection && detection.run); // the balls over the photo (correct.js)
  if (live && detection && detection.balls) {
    $("table").setBalls(detection.balls);
    $("table-caption").textContent = "the table as the camera saw it";
  }
}

// -- errors -----------------------------------------------------------------------------------
function clearedBefore() {
  return Number(localStorage.getItem(CLEARED_KEY) || 0);
}

function showErrors() {
  const list = $("errors");
  list.innerHTML = "";
  const shown = state.errors.filter((e) => (e.time || 0) > clearedBefore());
  $("btn-clear-errors").hidden = !shown.length;
  if (!shown.length) {
    list.innerHTML = '<li class="muted">none</li>';
    return;
  }
  for (const e of shown.slice(-ERRORS_SHOWN).reverse()) {
    const li = document.createElement("li");
    li.className = "error";
    const when = document.createElement("span");
    when.className = "when";
    when.textContent = clock(e.time);
    const what = document.createElement("strong");
    what.textContent = ` ${e.stage || ""} ${e.error || ""}: ${e.detail}`;
    li.append(when, what);
    if (e.hint) {
      const hint = document.createElement("p");
      hint.className = "hint";
      hint.textContent = `what to do: ${e.hint}`;
      li.appendChild(hint);
    }
    list.appendChild(li);
  }
}

function addError(e) {
  state.errors.push({ ...e, time: e.time || Date.now() / 1000 });
  if (e.stage === "µC") state.lastMcuError = e;
  showErrors();
  showNow();
}

// -- what the machine is doing, and the way out ------------------------------------------------
function lastError() {
  const shown = state.errors.filter((e) => (e.time || 0) > clearedBefore());
  return shown[shown.length - 1];
}

function nowMessage() {
  const s = state.status;
  if (!state.live) return ["warn", "reconnecting to the server…", "the page updates by itself once it is back"];
  if (!s) return ["info", "connecting…", ""];
  const robot = state.robotState;
  const tl = state.timeline;
  const failed = tl && (tl.outcome === "error" || tl.outcome === "no_shot");
  const err = lastError();
  const why = err ? `${err.detail}${err.hint ? ` — ${err.hint}` : ""}` : "";
  const press = s.virtual ? "press" : "press on the machine";
  if (robot === "error") {
    const mcu = state.lastMcuError;
    return ["error", "the machine stopped with an error",
            `${mcu ? mcu.detail : why || "see the errors"}. Way out: ${press} cancel to put ` +
            "the error lamp out, then take shot to try again."];
  }
  if (robot === "awaiting_shot" && failed) {
    return ["error", "the machine waits for a shot that will not come",
            `${why || "the last request failed"}. Way out: ${press} cancel to end the wait ` +
            "(else the machine gives up by itself), fix what the error says, then take shot."];
  }
  if (state.notice && Date.now() - state.notice.at < 8000) {
    return ["warn", state.notice.title, state.notice.detail];
  }
  if (robot === "cooldown") return ["info", "cancelled", "the machine ignores buttons for a moment"];
  if (tl && tl.outcome === "running") {
    const stage = tl.stages.find((st) => st.state === "running");
    const waiting = stage && stage.name === "plan" && state.planner && state.planner.state !== "ready";
    return ["info", `working: ${stage ? stage.name : "starting"}…`,
            waiting ? "the planner is still compiling (first start only): the plan waits for it" : ""];
  }
  if (["executing", "moving", "homing", "requesting", "awaiting_shot"].includes(robot)) {
    return ["info", `the machine is ${robot.replace("_", " ")}`, "cancel stops it"];
  }
  if (failed && tl.source !== "mcu") {
    return ["warn", "the last photo was not planned", why];
  }
  if (state.planner && state.planner.state === "warming") {
    return ["info", "the planner is compiling (first start only)",
            "a shot pressed now waits for it; later starts load it from the cache"];
  }
  const cam = s.links && s.links.camera;
  if (cam && cam.kind === "phone" && !cam.pages) {
    const live = location.protocol === "https:" ? ""
      : " (its live camera needs https: start the server with poolbot serve --https)";
    return ["warn", "no camera page is open", `open ${location.host}/camera on the phone${live},` +
            " or upload a photo there"];
  }
  return ["ok", "ready", s.virtual ? "press take shot: the robot photographs, plans and plays"
    : "press take shot on the machine"];
}

function showNow() {
  const [kind, title, detail] = nowMessage();
  const box = $("now");
  box.dataset.kind = kind;
  $("now-title").textContent = title;
  $("now-detail").textContent = detail;
}

function showRobot(robot, virtual) {
  for (const b of document.querySelectorAll("[data-button]")) b.disabled = !virtual;
  if (robot && robot.state) state.robotState = robot.state;
  $("robot-state").textContent = virtual
    ? (robot ? `machine: ${robot.state || ""}` : "")
    : "real board: use the machine's buttons";
}

function showGame(game) {
  if (!game) return;
  const parts = [`group ${game.group}`];
  if (game.shots !== undefined) parts.push(`${game.shots} shots`);
  if (game.racks !== undefined) parts.push(`rack ${game.racks}`);
  if (game.pots !== undefined) parts.push(`${game.pots} potted`);
  if (game.fouls !== undefined) parts.push(`${game.fouls} fouls`);
  if (game.last) parts.push(`last: ${game.last}`);
  $("game-state").textContent = parts.join(" · ");
}

// Over https, the certificate's fingerprint (a phone's browser asks the user to accept it).
async function showCertificate() {
  if (location.protocol !== "https:" || $("tls-fingerprint")) return;
  const tls = (await getJSON("/api/status").catch(() => ({}))).tls;
  if (!tls || $("tls-fingerprint")) return;
  const p = document.createElement("p");
  p.id = "tls-fingerprint";
  p.className = "muted tls";
  p.style.cssText = "margin: 0.25rem 1rem; font-size: 0.85em; overflow-wrap: anywhere";
  p.textContent = `https with this server's own certificate, SHA-256 ${tls.fingerprint}: ` +
    "a phone's browser warns about it once; accept it if it shows the same fingerprint";
  document.querySelector("header").after(p);
}

function showTimeline(tl) {
  state.timeline = tl;
  $("timeline").setTimeline(tl);
  showNow();
}

function hello(status) {
  state.status = status;
  $("table").setGeometry(status.table);
  showLinks(status.links);
  showPlanner(status.planner);
  showRobot(status.robot, status.virtual);
  showGame(status.game);
  state.errors = (status.errors || []).map((e) => ({ ...e, time: e.time || Date.now() / 1000 }));
  showErrors();
  if (status.robot && status.robot.balls) {
    $("table").setBalls(status.robot.balls);
    $("table-caption").textContent = "the virtual table now";
  } else if (!status.last_plan) {
    $("table-caption").textContent = "no table state yet: take a shot, or upload a photo";
  }
  if (status.last_plan && isRobots(status.last_plan_run)) {
    showPlan(status.last_plan, status.last_plan_run);
  }
  if (status.timeline) showTimeline(status.timeline);
  if (status.photo) showPhoto(status.photo, status.last_detection, false);
  $("token-form").hidden = !(status.auth && !token());
  showCertificate();
  showNow();
}

function onTable(e) {
  const table = $("table");
  const detail = e.detail || "";
  if (detail.startsWith("break") || detail.startsWith("table laid out")) {
    // A new rack or layout: the last rack's plan and paths are history, not this table's.
    table.clearPlan();
    table.setLowConfidence([]);
    state.pending = null;
    $("btn-replay").disabled = true;
  }
  if (detail.startsWith("shot") && state.pending) {
    const entry = { run: state.pending.run, time: e.time || Date.now() / 1000,
                    plan: state.pending.plan,
                    actual: { pocketed: e.pocketed || [], foul: !!e.foul,
                              first_contact: e.first_contact, paths: e.paths || null,
                              before: e.before || null } };
    state.pending = null;
    addHistory(entry);
    showPredicted(entry);
  }
  table.setBalls(e.balls);
  $("table-caption").textContent = detail ? `the table now — ${detail}` : "the table now";
  if (e.game) showGame(e.game);
}

const HANDLERS = {
  hello: (e) => hello(e.status),
  timeline: (e) => showTimeline(e.timeline),
  plan: (e) => showPlan(e.plan, e.run),
  photo: (e) => showPhoto(e.url, e.detection),
  error: (e) => addError(e),
  planner: (e) => showPlanner({ state: e.state, error: e.detail }),
  link: () => {
    if (state.status) refreshLinks();
  },
  robot: (e) => showMachineEvent(e),
  table: (e) => onTable(e),
  confirm: (e) => onConfirm(e),
  correction: (e) => onCorrection(e),
};

// Hints for the µC's own errors (firmware.controller codes).
const MCU_HINTS = {
  no_receipt: "the PC did not answer the shot request: check the serial link and the server",
  no_shot: "no shot came from the PC in time (see the errors above): press cancel, then take " +
    "shot again",
  bad_shot: "the shot was not executed; the planner or the link is at fault: see the log",
  homing_failed: "check the home sensors and that nothing blocks the gantry; press move",
  link_failed: "the machine's serial port failed: restart the server",
};

function showMachineEvent(e) {
  const line = $("robot-state");
  if (e.event === "position" || e.event === "cancel") {
    $("table").setGantry(e);
  } else if (e.event === "state") {
    state.robotState = e.state;
    line.textContent = `machine: ${e.state}${e.reason ? ` (${e.reason})` : ""}`;
  } else if (e.event === "shot_executed") {
    line.textContent = `machine: struck at ${deg(e.angle)}, power ${e.power}`;
    if (state.plan && state.plan.shot) state.pending = { plan: state.plan, run: state.planRun };
  } else if (e.event === "shot_ignored") {
    line.textContent = `machine: shot ignored (${e.reason})`;
  } else if (e.event === "press_ignored" || e.event === "presses_ignored") {
    const what = e.button || (e.buttons || []).join(" + ");
    state.notice = { at: Date.now(), title: `${what} was ignored`,
                     detail: `the machine is ${e.reason}: only cancel acts now` };
  } else if (e.event === "error") {
    addError({ stage: "µC", error: e.code, detail: e.detail, time: e.time,
               hint: MCU_HINTS[e.code] || "see the machine's error lamp; cancel puts it out" });
  } else if (e.event === "game_over") {
    line.textContent = e.detail;
  }
  showNow();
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
    const answer = await post(`/api/robot/${button}`);
    const st = answer.robot && answer.robot.state;
    if (button === "shot" && st && !["idle", "error"].includes(st)) {
      state.notice = { at: Date.now(), title: "take shot is ignored now",
                       detail: `the machine is ${st.replace("_", " ")}: press cancel to reset it` };
      showNow();
    }
  } catch (err) {
    addError({ stage: "robot", error: err.body?.error, detail: err.message, hint: err.body?.hint });
    if (err.status === 401) $("token-form").hidden = false;
  }
}

// The emergency stop (POST /api/robot/stop): it reaches a real board too, over the serial link,
// so it is never disabled like the virtual robot's buttons.
async function emergencyStop() {
  try {
    const answer = await post("/api/robot/stop");
    state.notice = { at: Date.now(), title: "stopped",
                     detail: answer.link && answer.link.detail || "the request in hand is cancelled" };
    showNow();
  } catch (err) {
    addError({ stage: "robot", error: err.body?.error, detail: err.message, hint: err.body?.hint });
    if (err.status === 401) $("token-form").hidden = false;
  }
}

function start() {
  $("btn-stop").addEventListener("click", emergencyStop);
  for (const b of document.querySelectorAll("[data-button]")) {
    b.addEventListener("click", () => press(b.dataset.button));
  }
  $("btn-replay").addEventListener("click", () => replay(state.plan));
  $("btn-replay-predicted").addEventListener("click", () => replay(state.selected.plan));
  $("btn-replay-actual").addEventListener("click",
    () => replay(state.selected.plan, state.selected.actual));
  $("btn-clear-errors").addEventListener("click", () => {
    localStorage.setItem(CLEARED_KEY, String(Date.now() / 1000));
    showErrors();
    showNow();
  });
  $("token-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    setToken($("token-input").value);
    $("token-form").hidden = true;
  });
  connectEvents("dashboard", (event) => {
    const handler = HANDLERS[event.type];
    if (handler) handler(event);
  }, (up) => {
    state.live = up;
    setPill("link-events", up, up ? "live" : "reconnecting");
    showNow();
  });
  setInterval(showNow, 2000); // notices expire
  document.body.dataset.ready = "1";
}

start();
