// The correction view: the detected balls drawn over the camera's photo (circle and number,
// low-confidence ones dashed and marked "?"), and the ways to fix a misread before the robot
// shoots from it — drag a ball, pick its number (two balls swap numbers), remove it, or
// double-click the photo to add a ball the camera missed. "re-plan" sends the whole corrected
// table state (POST /api/table/correct): it is saved with the run and planned again. With
// "confirm before every shot" on, a planned shot waits here for "confirm shot".
//
// Coordinates: the overlay's viewBox is the photo's own pixels (detection.image); a ball dragged
// to pixel (u, v) lands at the table point detection.to_table · (u, v, 1) (the plane of the ball
// centres), so what is drawn and what is planned from agree.

import { getJSON, post } from "./api.js";
import { ballColour } from "./balls.js";

const SVG = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

const view = {
  run: null, detection: null, balls: [], pixels: [], radii: [], detected: [], selected: null,
  dirty: false, waiting: null,
};

function lensOut(p) { // photo pixel → undistorted pixel (vision.lens, division model)
  const L = view.detection && view.detection.lens;
  if (!L) return p;
  const [k, cx, cy, s] = L;
  const dx = (p[0] - cx) / s, dy = (p[1] - cy) / s;
  const f = 1 / (1 + k * (dx * dx + dy * dy));
  return [cx + dx * f * s, cy + dy * f * s];
}

function lensIn(p) { // undistorted pixel → photo pixel (the root of k ru rd² - rd + ru = 0)
  const L = view.detection && view.detection.lens;
  if (!L) return p;
  const [k, cx, cy, s] = L;
  const dx = (p[0] - cx) / s, dy = (p[1] - cy) / s;
  const ru = Math.hypot(dx, dy);
  if (ru < 1e-12 || Math.abs(k) < 1e-12) return p;
  const rd = (1 - Math.sqrt(Math.max(1 - 4 * k * ru * ru, 0))) / (2 * k * ru);
  return [cx + dx * (rd / ru) * s, cy + dy * (rd / ru) * s];
}

function photoToTable(p) {
  const q = lensOut(p);
  return toTable(view.detection.to_table, q[0], q[1]);
}

function tableToPhoto(b) {
  return lensIn(fromTable(view.detection.to_table, b[0], b[1]));
}

function toTable(H, u, v) {
  const w = H[2][0] * u + H[2][1] * v + H[2][2];
  return [(H[0][0] * u + H[0][1] * v + H[0][2]) / w, (H[1][0] * u + H[1][1] * v + H[1][2]) / w];
}

function fromTable(H, x, y) { // the inverse homography, for balls added by number
  const [a, b, c] = H[0], [d, e, f] = H[1], [g, h, i] = H[2];
  const inv = [[e * i - f * h, c * h - b * i, b * f - c * e],
               [f * g - d * i, a * i - c * g, c * d - a * f],
               [d * h - e * g, b * g - a * h, a * e - b * d]];
  return toTable(inv, x, y);
}

function build() {
  const photo = $("photo");
  if (!photo || $("photo-overlay")) return;
  const wrap = document.createElement("div");
  wrap.className = "photo-wrap";
  photo.parentNode.insertBefore(wrap, photo);
  wrap.appendChild(photo);
  const svg = document.createElementNS(SVG, "svg");
  svg.id = "photo-overlay";
  svg.setAttribute("preserveAspectRatio", "none");
  svg.addEventListener("dblclick", addAt);
  wrap.appendChild(svg);
  const tools = $("correction");
  tools.innerHTML = `
    <p class="corr-row" id="corr-selected" hidden>ball <strong id="corr-which"></strong>:
      number <select id="corr-id" aria-label="ball number"></select>
      <button id="corr-remove" class="small danger">remove</button></p>
    <p class="corr-row">
      <button id="corr-apply" class="small" disabled>re-plan with corrections</button>
      <button id="corr-undo" class="small" disabled>undo corrections</button>
      <button id="corr-wide" class="small" title="show the photo across the page">enlarge</button>
      <button id="corr-confirm" class="primary" hidden>confirm shot</button>
      <label class="muted"><input type="checkbox" id="corr-setting"> confirm before every shot
      </label></p>
    <p id="corr-status" class="muted">drag a ball to move it, click it to renumber or remove
      it, double-click the photo to add a missed ball</p>`;
  const select = $("corr-id");
  for (let n = 0; n < 16; n++) select.add(new Option(String(n), String(n)));
  select.addEventListener("change", () => renumber(Number(select.value)));
  $("corr-remove").addEventListener("click", removeSelected);
  $("corr-apply").addEventListener("click", apply);
  $("corr-undo").addEventListener("click", () => { load(view.detection, view.run); });
  $("corr-confirm").addEventListener("click", confirmShot);
  $("corr-wide").addEventListener("click", () => {
    const wide = photo.closest("section").classList.toggle("wide");
    $("corr-wide").textContent = wide ? "smaller" : "enlarge";
  });
  $("corr-setting").addEventListener("change", (ev) => setting(ev.target.checked));
  getJSON("/api/table/confirmation").then(showSetting).catch(() => {});
}

function say(text, kind = "") {
  const s = $("corr-status");
  s.textContent = text;
  s.dataset.kind = kind;
}

function load(detection, run) {
  view.detection = detection;
  view.run = run;
  view.balls = (detection.balls || []).map((b) => (b ? [...b] : null));
  view.pixels = (detection.pixels || []).map((p) => (p ? [...p] : null));
  view.radii = [...(detection.radii || [])];
  view.selected = null;
  view.dirty = false;
  if (detection.corrected) {
    corrected(detection.corrected);
  }
  view.detected = view.balls.map((b) => (b ? [...b] : null));
  draw();
}

function corrected(balls) { // a correction saved already: its balls, their pixels from the plane
  view.balls = balls.map((b) => (b ? [...b] : null));
  if (!view.detection.to_table) return;
  view.balls.forEach((b, id) => {
    view.pixels[id] = b ? tableToPhoto(b) : null;
    if (b && !view.radii[id]) view.radii[id] = typicalRadius();
  });
}

function low(id) {
  const d = view.detection;
  const c = d.confidence ? d.confidence[id] : null;
  return c !== null && c !== undefined && c < (d.low_confidence ?? 0.3);
}

function typicalRadius() {
  const r = view.radii.filter((x) => x);
  return r.length ? r.reduce((a, b) => a + b, 0) / r.length : (view.detection.image[0] / 80);
}

function draw() {
  const svg = $("photo-overlay");
  const d = view.detection;
  svg.innerHTML = "";
  if (!d || !d.image) { svg.setAttribute("hidden", ""); return; }
  svg.removeAttribute("hidden");
  svg.setAttribute("viewBox", `0 0 ${d.image[0]} ${d.image[1]}`);
  const font = Math.max(typicalRadius() * 1.4, d.image[0] / 40);
  const ring = (id) => Math.max(view.radii[id] || typicalRadius(), d.image[0] / 150);
  view.pixels.forEach((p, id) => {
    if (!p || !view.balls[id]) return;
    const g = document.createElementNS(SVG, "g");
    g.setAttribute("class", "oball" + (low(id) ? " low" : "") +
      (view.selected === id ? " selected" : ""));
    g.dataset.ball = String(id);
    const c = document.createElementNS(SVG, "circle");
    c.setAttribute("cx", p[0]);
    c.setAttribute("cy", p[1]);
    c.setAttribute("r", ring(id));
    c.setAttribute("stroke", ballColour(id));
    const t = document.createElementNS(SVG, "text");
    t.setAttribute("x", p[0] + ring(id) * 1.1);
    t.setAttribute("y", p[1] - ring(id) * 0.6);
    t.setAttribute("font-size", font);
    t.textContent = `${id}${low(id) ? "?" : ""}`;
    g.append(c, t);
    g.addEventListener("pointerdown", (ev) => startDrag(ev, id));
    svg.appendChild(g);
  });
  const sel = view.selected;
  $("corr-selected").hidden = sel === null;
  if (sel !== null) {
    $("corr-which").textContent = String(sel);
    $("corr-id").value = String(sel);
  }
  $("corr-apply").disabled = !view.dirty;
  $("corr-undo").disabled = !view.dirty;
}

function photoPoint(ev) {
  const svg = $("photo-overlay");
  const pt = svg.createSVGPoint();
  pt.x = ev.clientX;
  pt.y = ev.clientY;
  const p = pt.matrixTransform(svg.getScreenCTM().inverse());
  return [p.x, p.y];
}

function changed() {
  view.dirty = true;
  draw();
  say("corrected: press re-plan to plan from this table", "warn");
}

function startDrag(ev, id) {
  ev.preventDefault();
  const svg = $("photo-overlay");
  const start = photoPoint(ev);
  let moved = false;
  const move = (e) => {
    const p = photoPoint(e);
    if (!moved && Math.hypot(p[0] - start[0], p[1] - start[1]) < typicalRadius() * 0.3) return;
    moved = true;
    view.pixels[id] = p;
    view.balls[id] = photoToTable(p);
    const g = svg.querySelector(`g[data-ball='${id}']`);
    if (g) { // cheap live feedback; the full redraw follows on release
      g.querySelector("circle").setAttribute("cx", p[0]);
      g.querySelector("circle").setAttribute("cy", p[1]);
    }
  };
  const up = () => {
    window.removeEventListener("pointermove", move);
    window.removeEventListener("pointerup", up);
    view.selected = id;
    if (moved) changed(); else draw();
  };
  window.addEventListener("pointermove", move);
  window.addEventListener("pointerup", up);
}

function renumber(to) {
  const from = view.selected;
  if (from === null || from === to) return;
  // the two balls swap numbers (a misread usually confuses two of them)
  [view.balls[from], view.balls[to]] = [view.balls[to], view.balls[from]];
  [view.pixels[from], view.pixels[to]] = [view.pixels[to], view.pixels[from]];
  [view.radii[from], view.radii[to]] = [view.radii[to], view.radii[from]];
  view.selected = to;
  changed();
}

function removeSelected() {
  if (view.selected === null) return;
  view.balls[view.selected] = null;
  view.pixels[view.selected] = null;
  view.selected = null;
  changed();
}

function addAt(ev) {
  if (!view.detection || !view.detection.to_table || ev.target.closest("g")) return;
  const id = view.balls.findIndex((b) => !b);
  if (id < 0) return;
  const p = photoPoint(ev);
  view.pixels[id] = p;
  view.balls[id] = photoToTable(p);
  view.radii[id] = view.radii[id] || typicalRadius();
  view.selected = id;
  changed();
}

async function apply() {
  say("planning again from the corrected table…");
  $("corr-apply").disabled = true;
  try {
    const out = await post("/api/table/correct", { run: view.run, balls: view.balls });
    view.dirty = false;
    view.detected = view.balls.map((b) => (b ? [...b] : null));
    draw();
    say(out.planned === "now"
      ? `correction saved with run ${out.run}; planned again: ${out.plan?.message || "no shot"}`
      : `correction saved with run ${out.run}; the waiting shot is planned again — confirm it ` +
        "when it comes back", "ok");
  } catch (err) {
    $("corr-apply").disabled = false;
    say(`not accepted: ${err.message}${err.body?.hint ? ` (${err.body.hint})` : ""}`, "error");
  }
}

async function confirmShot() {
  try {
    await post("/api/table/confirm", { run: view.waiting });
    say("confirmed: the shot is sent", "ok");
  } catch (err) {
    say(`not confirmed: ${err.message}`, "error");
  }
  $("corr-confirm").hidden = true;
}

function showSetting(s) {
  // data-saved is the server's answer; `checked` alone flips on the click, before the answer
  $("corr-setting").checked = !!s.confirm_before_shot;
  $("corr-setting").dataset.saved = String(!!s.confirm_before_shot);
  if (s.pending) onConfirm({ state: "waiting", run: s.pending.run, wait_s: s.pending.left_s });
}

async function setting(on) {
  try {
    showSetting(await post("/api/table/confirmation", { confirm_before_shot: on }));
  } catch (err) {
    $("corr-setting").checked = !on;
    say(`the setting was not changed: ${err.message}`, "error");
  }
}

// -- the dashboard's hooks ----------------------------------------------------------------------
export function showCorrection(detection, run) {
  build();
  if (!detection || !detection.balls || !detection.image) {
    view.detection = null;
    draw();
    return;
  }
  load(detection, run);
}

export function onConfirm(e) {
  build();
  const button = $("corr-confirm");
  if (e.state === "setting") {
    $("corr-setting").checked = !!e.confirm_before_shot;
    $("corr-setting").dataset.saved = String(!!e.confirm_before_shot);
    return;
  }
  if (e.state === "waiting") {
    view.waiting = e.run;
    button.hidden = false;
    say(`the shot of run ${e.run} waits for your confirmation (${Math.round(e.wait_s)} s): ` +
        "check the balls on the photo, correct and re-plan, or confirm", "warn");
  } else {
    view.waiting = null;
    button.hidden = true;
    if (e.state !== "confirmed") say(`${e.state}: ${e.detail || ""}`, "warn");
  }
}

export function onCorrection(e) {
  build();
  if (!view.detection || e.run !== view.run || view.dirty) return;
  view.detection.corrected = e.balls;
  corrected(e.balls);
  view.detected = view.balls.map((b) => (b ? [...b] : null));
  draw();
  say(`corrected on a dashboard: ${(e.changes || []).join(", ") || "no change"}`, "ok");
}

export { toTable, fromTable };

build(); // the setting is there before the first photo

