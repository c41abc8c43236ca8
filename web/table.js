// <pool-table>: the table drawn to scale in SVG (table frame, metres; y drawn upwards), its
// balls in colour with their numbers, and a plan on top: cue line, ghost ball, end-effector,
// predicted paths of every moving ball, and the runners-up as faint cue lines. When new balls
// arrive after the plan (the shot was played), the plan stays drawn, faded. The geometry
// (sizes, pockets, striker) is the server's (physics.geometry, in /api/status "table"): nothing
// is drawn before it arrives.

import { ballColour, ghostBall, isStripe } from "./balls.js";

const SVG = "http://www.w3.org/2000/svg";
const RAIL = 0.07; // m of rail drawn around the cushion noses
const ALT_LENGTH = 0.5; // m, length of a runner-up's cue line
const AIM_LENGTH = 2.5; // m, the chosen shot's cue line is clipped by the table
const LABEL_OUT = 0.045; // m, how far outside the cushion line a pocket's number is written
const PORTRAIT_BELOW = 600; // px: a narrower table (a phone) is drawn upright, foot at the top

function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

// Also: the pockets' numbers (0-5, as the messages name them), balls identified with low
// confidence ringed, a runner-up drawn in place of the chosen shot when picked, the replay of a
// shot (the balls moved along its paths in real time), and the drawing upright on a phone.
class PoolTable extends HTMLElement {
  constructor() {
    super();
    this.geometry = null;
    this.balls = null;
    this.plan = null;
    this.shown = null; // a runner-up drawn instead of the chosen shot
    this.lowConfidence = new Set();
    this.replaying = null;
  }

  connectedCallback() {
    this.render();
    // Turn the drawing when the element crosses the phone width (a rotated phone, a resize).
    this.resizes = new ResizeObserver(() => {
      const portrait = this.clientWidth < PORTRAIT_BELOW;
      if (portrait !== (this.dataset.portrait === "1") && !this.replaying) this.render();
    });
    this.resizes.observe(this);
  }

  disconnectedCallback() {
    if (this.resizes) this.resizes.disconnect();
  }

  setGeometry(g) {
    this.geometry = { ...(this.geometry || {}), ...g };
    this.render();
  }

  setBalls(balls) {
    this.balls = balls;
    this.render();
  }

  // Balls the camera identified with low confidence (ids), ringed on the table.
  setLowConfidence(ids) {
    this.lowConfidence = new Set(ids || []);
    this.render();
  }

  // Draw runner-up `alt` (its cue line and paths) in place of the chosen shot; null: the chosen.
  showAlternative(alt) {
    this.shown = alt;
    this.render();
  }

  setPlan(plan) {
    this.shown = null;
    this.plan = plan;
    if (plan && plan.balls) this.balls = plan.balls;
    this.render();
  }

  // The machine's striker tip where the µC last reported it (live during motion).
  setGantry(pose) {
    this.gantry = pose;
    let mark = this.querySelector(".gantry");
    if (!mark) {
      this.render();
      return;
    }
    mark.setAttribute("transform", this.gantryTransform(pose));
  }

  gantryTransform(p) {
    const deg = (-p.angle * 180) / Math.PI;
    return `translate(${this.px(p.x)} ${this.py(p.y)}) rotate(${deg})`;
  }

  drawGantry(svg) {
    const g = el("g", { class: "gantry", transform: this.gantryTransform(this.gantry) }, svg);
    const back = this.geometry.striker_length;
    el("line", { x1: 0, y1: 0, x2: -back, y2: 0, class: "gantry-body" }, g);
    el("circle", { r: 0.006, class: "gantry-tip" }, g);
  }

  clearPlan() {
    this.plan = null;
    this.shown = null;
    this.render();
  }

  // The drawing turned a quarter (table x upwards), its text upright again: on a phone the
  // table then fills the screen's width at twice the scale.
  toPortrait(svg) {
    const [x0, y0, w, h] = svg.getAttribute("viewBox").split(" ").map(Number);
    const world = el("g", { transform: "rotate(-90)", class: "portrait" });
    while (svg.firstChild) world.appendChild(svg.firstChild);
    svg.appendChild(world);
    svg.setAttribute("viewBox", `${y0} ${-(x0 + w)} ${h} ${w}`);
    for (const t of world.querySelectorAll("text")) {
      const x = t.getAttribute("x"), y = t.getAttribute("y");
      t.setAttribute("transform", x !== null ? `rotate(90 ${x} ${y})` : "rotate(90)");
    }
    this.dataset.portrait = "1";
  }

  // Pocket centres in pocket-number order: the server's geometry, else DESIGN's six.
  pocketCentres() {
    const g = this.geometry;
    if (g.pockets) return g.pockets;
    const { length: L, width: W } = g;
    return [[0, 0], [L / 2, 0], [L, 0], [L, W], [L / 2, W], [0, W]];
  }

  drawPocketLabels(svg) {
    const { length: L, width: W } = this.geometry;
    const present = this.geometry.pocket_present; // the server's geometry: false = no pocket
    this.pocketCentres().forEach(([x, y], p) => {
      if (present && !present[p]) return;
      const dx = x <= 0 ? -1 : x >= L ? 1 : 0, dy = y <= 0 ? -1 : y >= W ? 1 : 0;
      const s = dx && dy ? LABEL_OUT * 0.75 : LABEL_OUT;
      const t = el("text", { x: this.px(x + dx * s + (dx ? 0 : 0.05)),
                             y: this.py(y + dy * s), class: "pocket-label", "data-pocket": p,
                             "text-anchor": "middle", "dominant-baseline": "central" }, svg);
      t.textContent = String(p);
    });
  }

  // Move the balls along `paths` ({dt, balls: {id: [[x, y]…]}}) from `start` (the table the
  // shot was played on), in real time; `done()` after the last sample. Returns a stop function.
  replay(start, paths, done = () => {}) {
    this.stopReplay();
    const saved = this.balls;
    this.balls = start;
    this.render();
    const tracks = Object.entries(paths.balls || {});
    const steps = Math.max(1, ...tracks.map(([, t]) => t.length));
    const t0 = performance.now();
    const frame = () => {
      const i = Math.floor((performance.now() - t0) / 1000 / paths.dt);
      for (const [id, track] of tracks) {
        const ball = this.querySelector(`.balls .ball[data-ball='${id}']`);
        if (!ball || !track.length) continue;
        const p = track[Math.min(i, track.length - 1)];
        ball.setAttribute("transform", `translate(${this.px(p[0])} ${this.py(p[1])})`);
        ball.style.opacity = i >= track.length && track.length < steps ? "0" : "";
      }
      if (i < steps) {
        this.replaying.id = requestAnimationFrame(frame);
      } else {
        this.stopReplay();
        done();
      }
    };
    this.replaying = { id: requestAnimationFrame(frame), saved };
    this.dataset.replaying = "1";
    return () => this.stopReplay();
  }

  stopReplay() {
    if (!this.replaying) return;
    cancelAnimationFrame(this.replaying.id);
    this.balls = this.replaying.saved;
    this.replaying = null;
    delete this.dataset.replaying;
    this.render();
  }

  // table frame → SVG user units (metres, y down)
  px(x) { return x; }
  py(y) { return this.geometry.width - y; }

  render() {
    this.innerHTML = "";
    if (!this.geometry) return;
    const { length: L, width: W, ball_radius: R } = this.geometry;
    const svg = el("svg", {
      viewBox: `${-RAIL} ${-RAIL} ${L + 2 * RAIL} ${W + 2 * RAIL}`,
      role: "img", "aria-label": "pool table", class: "table-svg",
    });
    this.appendChild(svg);
    el("rect", { x: -RAIL, y: -RAIL, width: L + 2 * RAIL, height: W + 2 * RAIL,
                 rx: 0.03, class: "rail" }, svg);
    el("rect", { x: 0, y: 0, width: L, height: W, class: "cloth" }, svg);
    this.drawPockets(svg);
    this.drawPocketLabels(svg);
    el("line", { x1: L / 4, y1: 0, x2: L / 4, y2: W, class: "head-string" }, svg);
    el("circle", { cx: 3 * L / 4, cy: W / 2, r: 0.006, class: "spot" }, svg);
    if (this.plan) this.drawPlan(svg);
    if (this.balls) this.drawBalls(svg, this.balls, R);
    if (this.gantry) this.drawGantry(svg);
    if (this.clientWidth && this.clientWidth < PORTRAIT_BELOW) this.toPortrait(svg);
  }

  drawPockets(svg) {
    const { pockets, pocket_present: present, corner_mouth: wc, side_mouth: ws } = this.geometry;
    pockets.forEach(([x, y], p) => {
      if (!present[p]) return;
      const side = p === 1 || p === 4; // pocket numbers of DESIGN.md
      el("circle", { cx: this.px(x), cy: this.py(y), r: side ? ws * 0.45 : wc * 0.5,
                     class: "pocket" }, svg);
    });
    // The facings (physics.geometry): from each jaw point to the facing's end, into the pocket.
    const { jaws, facings } = this.geometry;
    if (!jaws || !facings) return;
    facings.forEach(([, end], q) => {
      if (!present[Math.floor(q / 2)]) return;
      el("line", { x1: this.px(jaws[q][0]), y1: this.py(jaws[q][1]), x2: this.px(end[0]),
                   y2: this.py(end[1]), class: "facing", stroke: "#3a2a1a",
                   "stroke-width": 0.006 }, svg);
    });
  }

  drawBalls(svg, balls, R) {
    const layer = el("g", { class: "balls" }, svg);
    balls.forEach((b, id) => {
      if (!b) return;
      const g = el("g", { class: "ball", "data-ball": id,
                          transform: `translate(${this.px(b[0])} ${this.py(b[1])})` }, layer);
      const colour = ballColour(id);
      if (isStripe(id)) {
        el("circle", { r: R, fill: "#f8f8f0", class: "ball-body" }, g);
        const clip = `clip-${id}`;
        const cp = el("clipPath", { id: clip }, g);
        el("circle", { r: R }, cp);
        el("rect", { x: -R, y: -R * 0.55, width: 2 * R, height: R * 1.1, fill: colour,
                     "clip-path": `url(#${clip})` }, g);
        el("circle", { r: R, fill: "none", class: "ball-edge" }, g);
      } else {
        el("circle", { r: R, fill: colour, class: "ball-body ball-edge" }, g);
      }
      if (this.lowConfidence.has(id)) {
        el("circle", { r: R * 1.35, class: "low-confidence" }, g);
      }
      if (id > 0) {
        el("circle", { r: R * 0.56, fill: "#fff" }, g);
        const t = el("text", { class: "ball-number", "text-anchor": "middle",
                               "dominant-baseline": "central", "font-size": R * 0.8 }, g);
        t.textContent = String(id);
      }
    });
  }

  drawPlan(svg) {
    const plan = this.shown ? { ...this.plan, ...this.shown, alternatives: [] } : this.plan;
    const R = this.geometry.ball_radius;
    // Once the table has moved on (the shot was played), the plan stays, faded, as "last shot".
    const past = plan.balls && this.balls !== plan.balls;
    const layer = el("g", { class: past ? "plan past" : "plan" }, svg);
    const balls = plan.balls || this.balls || [];
    const cue = balls[0];
    for (const alt of plan.alternatives || []) {
      if (!cue || !alt.shot) continue;
      const a = alt.shot.angle;
      el("line", { x1: this.px(cue[0]), y1: this.py(cue[1]),
                   x2: this.px(cue[0] + ALT_LENGTH * Math.cos(a)),
                   y2: this.py(cue[1] + ALT_LENGTH * Math.sin(a)), class: "alt-line" }, layer);
    }
    const paths = (plan.paths && plan.paths.balls) || {};
    for (const [id, pts] of Object.entries(paths)) {
      if (!pts.length) continue;
      const d = pts.map((p, i) => `${i ? "L" : "M"}${this.px(p[0])} ${this.py(p[1])}`).join("");
      el("path", { d, class: `path path-${id === "0" ? "cue" : "object"}`,
                   stroke: id === "0" ? "#ffffff" : ballColour(Number(id)),
                   "data-ball": id }, layer);
    }
    const shot = plan.shot;
    if (!shot || !cue) return;
    el("line", { x1: this.px(cue[0]), y1: this.py(cue[1]),
                 x2: this.px(cue[0] + AIM_LENGTH * Math.cos(shot.angle)),
                 y2: this.py(cue[1] + AIM_LENGTH * Math.sin(shot.angle)),
                 class: "cue-line" }, layer);
    const fc = plan.predicted && plan.predicted.first_contact;
    const ghost = fc !== null && fc !== undefined ? ghostBall(cue, balls[fc], shot.angle, R) : null;
    if (ghost) {
      el("circle", { cx: this.px(ghost[0]), cy: this.py(ghost[1]), r: R,
                     class: "ghost-ball" }, layer);
    }
    // The end-effector: the striker tip and its body behind it along the shot line.
    const back = this.geometry.striker_length;
    el("line", { x1: this.px(shot.x), y1: this.py(shot.y),
                 x2: this.px(shot.x - back * Math.cos(shot.angle)),
                 y2: this.py(shot.y - back * Math.sin(shot.angle)), class: "striker" }, layer);
    el("circle", { cx: this.px(shot.x), cy: this.py(shot.y), r: 0.008,
                   class: "effector" }, layer);
  }
}

customElements.define("pool-table", PoolTable);
