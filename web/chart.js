// <score-chart>: the planner's sweep, the score of every aim it simulated, one line per power,
// on a fixed scale (the same from shot to shot), with the chosen shot marked inside it.
// The sweep is the plan's own (physics.planner.Sweep.to_json): {angle_step_deg, scores}, score i
// at i × angle_step_deg; one adapter, sweepSeries(), also reads {angles: [deg…], scores} (a
// server's separate chart); scores is one list per power, null where the robot cannot take the
// shot.

const SVG = "http://www.w3.org/2000/svg";
const WIDTH = 380, HEIGHT = 190;
const LEFT = 34, RIGHT = 8, TOP = 20, BOTTOM = 34; // the legend's row lies above TOP
// The fixed scale: an aim as aimed scores −2.5 (a scratch) to +4 (four balls potted); the chosen
// shot's expected score adds up to +2 for the position it leaves. Beyond it a score sits on its
// edge, labelled "off scale" (a −10 for potting the eight early, a +10 winning on it).
export const SCORE_RANGE = [-3, 4];
const LABEL_GAP = 6; // px between the chosen dot and its label
const POWER_CLASSES = ["power-1", "power-2", "power-3"];
const POWER_NAMES = ["soft", "medium", "hard"];

function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

// The one reader of a sweep: {angles: [deg], scores: [[score|null] per power]} or null.
export function sweepSeries(sweep) {
  if (!sweep || !Array.isArray(sweep.scores) || !sweep.scores.length) return null;
  const n = sweep.scores[0].length;
  if (!n) return null;
  const angles = Array.isArray(sweep.angles) ? sweep.angles
    : Array.from({ length: n }, (_, i) => i * sweep.angle_step_deg);
  return { angles, scores: sweep.scores };
}

const clamp = (v) => Math.min(SCORE_RANGE[1], Math.max(SCORE_RANGE[0], v));

class ScoreChart extends HTMLElement {
  connectedCallback() {
    this.render();
  }

  setData(sweep, plan) {
    this.sweep = sweep;
    this.plan = plan;
    this.render();
  }

  render() {
    this.innerHTML = "";
    const svg = el("svg", { viewBox: `0 0 ${WIDTH} ${HEIGHT}`, class: "chart-svg",
                            role: "img", "aria-label": "score over aim per power" });
    this.appendChild(svg);
    const [lo, hi] = SCORE_RANGE;
    const x = (deg) => LEFT + (deg / 360) * (WIDTH - LEFT - RIGHT);
    const y = (v) => TOP + ((hi - clamp(v)) / (hi - lo)) * (HEIGHT - TOP - BOTTOM);
    for (let v = lo; v <= hi; v += 1) {
      el("line", { x1: LEFT, y1: y(v), x2: WIDTH - RIGHT, y2: y(v),
                   class: v === 0 ? "zero" : "grid" }, svg);
      const t = el("text", { x: LEFT - 4, y: y(v) + 3, "text-anchor": "end", class: "tick" }, svg);
      t.textContent = v > 0 ? `+${v}` : String(v);
    }
    for (const deg of [0, 90, 180, 270, 360]) {
      const t = el("text", { x: x(deg), y: HEIGHT - BOTTOM + 12, "text-anchor": "middle",
                             class: "tick" }, svg);
      t.textContent = `${deg}°`;
    }
    const xl = el("text", { x: (LEFT + WIDTH - RIGHT) / 2, y: HEIGHT - 6, "text-anchor": "middle",
                            class: "axis-label" }, svg);
    xl.textContent = "aim: direction of the cue ball (° counter-clockwise from +x)";
    const yl = el("text", { x: 9, y: (TOP + HEIGHT - BOTTOM) / 2, "text-anchor": "middle",
                            class: "axis-label",
                            transform: `rotate(-90 9 ${(TOP + HEIGHT - BOTTOM) / 2})` }, svg);
    yl.textContent = "score";
    const series = sweepSeries(this.sweep);
    if (!series) {
      const t = el("text", { x: (LEFT + WIDTH) / 2, y: HEIGHT / 2 - 8, "text-anchor": "middle",
                             class: "chart-empty" }, svg);
      t.textContent = this.plan ? "this plan has no sweep (no shot was simulated)" : "no plan yet";
    } else {
      series.scores.forEach((row, p) => {
        let d = "", pen = false;
        row.forEach((v, i) => {
          if (v === null || !Number.isFinite(v)) { pen = false; return; }
          d += `${pen ? "L" : "M"}${x(series.angles[i]).toFixed(1)} ${y(v).toFixed(1)}`;
          pen = true;
        });
        el("path", { d, class: `series ${POWER_CLASSES[p]}`, "data-power": p + 1 }, svg);
      });
    }
    const shot = this.plan && this.plan.shot;
    if (shot) {
      const deg = (shot.angle * 180) / Math.PI;
      el("line", { x1: x(deg), y1: TOP, x2: x(deg), y2: HEIGHT - BOTTOM,
                   class: `chosen ${POWER_CLASSES[shot.power - 1]}` }, svg);
      if (this.plan.score !== null && this.plan.score !== undefined) {
        const off = this.plan.score > hi || this.plan.score < lo;
        el("circle", { cx: x(deg), cy: y(this.plan.score), r: 4, class: "chosen-dot",
                       "data-off-scale": off ? "1" : "0" }, svg);
        // Above the dot, or below it near the top, so that it never meets the legend.
        const above = y(this.plan.score) - LABEL_GAP > TOP + 8;
        const t = el("text", { x: x(deg) + (deg > 270 ? -LABEL_GAP : LABEL_GAP),
                               y: y(this.plan.score) + (above ? -LABEL_GAP : LABEL_GAP + 8),
                               "text-anchor": deg > 270 ? "end" : "start",
                               class: "chosen-label" }, svg);
        t.textContent = `chosen ${this.plan.score.toFixed(2)}${off ? " (off scale)" : ""}`;
      }
    }
    const legend = el("g", { class: "legend" }, svg);
    POWER_NAMES.forEach((name, p) => {
      el("rect", { x: LEFT + 4 + p * 58, y: 4, width: 10, height: 4,
                   class: `swatch ${POWER_CLASSES[p]}` }, legend);
      const t = el("text", { x: LEFT + 17 + p * 58, y: 10, class: "tick" }, legend);
      t.textContent = name;
    });
  }
}

customElements.define("score-chart", ScoreChart);
