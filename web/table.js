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

function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

class PoolTable extends HTMLElement {
  constructor() {
    super();
    this.geometry = null;
    this.balls = null;
    this.plan = null;
  }

  connectedCallback() {
    this.render();
  }

  setGeometry(g) {
    this.geometry = { ...(this.geometry || {}), ...g };
    this.render();
  }

  setBalls(balls) {
    this.balls = balls;
    this.render();
  }

  setPlan(plan) {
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
    el("line", { x1: L / 4, y1: 0, x2: L / 4, y2: W, class: "head-string" }, svg);
    el("circle", { cx: 3 * L / 4, cy: W / 2, r: 0.006, class: "spot" }, svg);
    if (this.plan) this.drawPlan(svg);
    if (this.balls) this.drawBalls(svg, this.balls, R);
    if (this.gantry) this.drawGantry(svg);
  }

  drawPockets(svg) {
    const { pockets, pocket_present: present, corner_mouth: wc, side_mouth: ws } = this.geometry;
    pockets.forEach(([x, y], p) => {
      if (!present[p]) return;
      const side = p === 1 || p === 4; // pocket numbers of DESIGN.md
      el("circle", { cx: this.px(x), cy: this.py(y), r: side ? ws * 0.45 : wc * 0.5,
                     class: "pocket" }, svg);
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
      if (id > 0) {
        el("circle", { r: R * 0.48, fill: "#fff" }, g);
        const t = el("text", { class: "ball-number", "text-anchor": "middle",
                               "dominant-baseline": "central", "font-size": R * 0.62 }, g);
        t.textContent = String(id);
      }
    });
  }

  drawPlan(svg) {
    const plan = this.plan;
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
