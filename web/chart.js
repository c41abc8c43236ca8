// <score-chart>: the planner's score of every candidate angle, one line per power, with the
// chosen shot marked. Data: the plan's sweep, {angle_step_deg, scores: [[power 1...],
// [power 2...], [power 3...]]}, angle i at i × angle_step_deg (null where the robot cannot take
// the shot).

const SVG = "http://www.w3.org/2000/svg";
const WIDTH = 360, HEIGHT = 150, PAD = 26;
const POWER_CLASSES = ["power-1", "power-2", "power-3"];

function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

class ScoreChart extends HTMLElement {
  connectedCallback() {
    this.render();
  }

  setData(sweep, shot) {
    this.sweep = sweep;
    this.shot = shot;
    this.render();
  }

  render() {
    this.innerHTML = "";
    const svg = el("svg", { viewBox: `0 0 ${WIDTH} ${HEIGHT}`, class: "chart-svg",
                            role: "img", "aria-label": "score over angle per power" });
    this.appendChild(svg);
    const sweep = this.sweep;
    if (!sweep || !sweep.scores || !sweep.scores.length || !sweep.scores[0].length) {
      const t = el("text", { x: WIDTH / 2, y: HEIGHT / 2, "text-anchor": "middle",
                             class: "chart-empty" }, svg);
      t.textContent = "no sweep yet";
      return;
    }
    const all = sweep.scores.flat().filter((v) => v !== null && Number.isFinite(v));
    let lo = Math.min(...all), hi = Math.max(...all);
    if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
    const x = (deg) => PAD + (deg / 360) * (WIDTH - 2 * PAD);
    const y = (v) => HEIGHT - PAD - ((v - lo) / (hi - lo)) * (HEIGHT - 2 * PAD);
    el("line", { x1: PAD, y1: HEIGHT - PAD, x2: WIDTH - PAD, y2: HEIGHT - PAD,
                 class: "axis" }, svg);
    el("line", { x1: PAD, y1: PAD, x2: PAD, y2: HEIGHT - PAD, class: "axis" }, svg);
    for (const deg of [0, 90, 180, 270, 360]) {
      const t = el("text", { x: x(deg), y: HEIGHT - 8, "text-anchor": "middle",
                             class: "tick" }, svg);
      t.textContent = `${deg}°`;
    }
    for (const [v, anchor] of [[hi, PAD + 4], [lo, HEIGHT - PAD]]) {
      const t = el("text", { x: 2, y: anchor, class: "tick" }, svg);
      t.textContent = v.toFixed(1);
    }
    if (lo < 0 && hi > 0) {
      el("line", { x1: PAD, y1: y(0), x2: WIDTH - PAD, y2: y(0), class: "zero" }, svg);
    }
    sweep.scores.forEach((series, p) => {
      let d = "", pen = false;
      series.forEach((v, i) => {
        if (v === null || !Number.isFinite(v)) { pen = false; return; }
        d += `${pen ? "L" : "M"}${x(i * sweep.angle_step_deg).toFixed(1)} ${y(v).toFixed(1)}`;
        pen = true;
      });
      el("path", { d, class: `series ${POWER_CLASSES[p]}`, "data-power": p + 1 }, svg);
    });
    if (this.shot) {
      const deg = (this.shot.angle * 180) / Math.PI;
      el("line", { x1: x(deg), y1: PAD, x2: x(deg), y2: HEIGHT - PAD,
                   class: `chosen ${POWER_CLASSES[this.shot.power - 1]}` }, svg);
    }
    const legend = el("g", { class: "legend" }, svg);
    ["soft", "medium", "hard"].forEach((name, p) => {
      el("rect", { x: WIDTH - PAD - 150 + p * 52, y: 4, width: 10, height: 4,
                   class: `swatch ${POWER_CLASSES[p]}` }, legend);
      const t = el("text", { x: WIDTH - PAD - 137 + p * 52, y: 10, class: "tick" }, legend);
      t.textContent = name;
    });
  }
}

customElements.define("score-chart", ScoreChart);
