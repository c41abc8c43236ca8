// The calibration card of the dashboard (issue 12): shots recorded for the fit (and those left
// out, with why), the values in use, the last fit's values ± uncertainty against their start,
// its residuals before and after, and "calibrate now" (the fit runs on the server in the
// background; the robot keeps playing). State from GET /api/calibration and "calibration"
// events.

import { connectEvents, getJSON, post } from "./api.js";

const RESIDUALS = [
  ["cue ball rest, median mm", "cue_rest_mm_median", 1, 1],
  ["object ball rest, median mm", "object_rest_mm_median", 1, 1],
  ["first contact agrees, %", "first_contact_agree", 100, 0],
  ["balls dropped agree, %", "pocketed_agree", 100, 0],
];

function el(tag, attrs = {}, text = "") {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text !== "") node.textContent = text;
  return node;
}

function num(v, digits = 4) {
  return typeof v === "number" && isFinite(v) ? Number(v.toPrecision(digits)).toString() : "–";
}

function buildCard() {
  const card = el("section", { class: "card calibration-card", id: "calibration-card" });
  card.appendChild(el("h2", {}, "Calibration"));
  card.appendChild(el("p", { id: "cal-records" }, "–"));
  card.appendChild(el("p", { id: "cal-state", class: "muted", role: "status" }, ""));
  const buttons = el("div", { class: "buttons" });
  const fit = el("button", { id: "cal-fit", type: "button" }, "calibrate now");
  fit.addEventListener("click", calibrateNow);
  buttons.appendChild(fit);
  card.appendChild(buttons);
  const values = el("table", { id: "cal-values", class: "outcome" });
  values.appendChild(el("thead")).appendChild(rowOf("th", ["", "start", "fitted", "± 1σ"]));
  values.appendChild(el("tbody", { id: "cal-values-body" }));
  card.appendChild(values);
  const residuals = el("table", { id: "cal-residuals", class: "outcome", hidden: "" });
  residuals.appendChild(el("thead")).appendChild(rowOf("th", ["residuals", "before", "after"]));
  residuals.appendChild(el("tbody", { id: "cal-residuals-body" }));
  card.appendChild(residuals);
  card.appendChild(el("ul", { id: "cal-left-out", class: "muted" }));
  const main = document.querySelector("main");
  main.appendChild(card);
}

function rowOf(cell, texts) {
  const tr = el("tr");
  texts.forEach((t, i) => tr.appendChild(el(i === 0 && cell === "td" ? "th" : cell, {}, t)));
  return tr;
}

let shown = -1; // the version of the status on the card: an older answer never overwrites it

// A fitted figure's spread: its 1 σ, "unobserved" where the records do not see it, and a mark
// where they see it but not to the fit's target (physics.calibrate.observe: ±3 % at 95 %).
function spread(c, target) {
  if (!c.observed) return "unobserved";
  const to = target == null ? "the target" : `±${Math.round(100 * target)} %`;
  return num(c.sigma, 2) + (c.to_target === false ? ` (not to ${to})` : "");
}

function show(s) {
  if (s.version < shown) return;
  shown = s.version;
  document.getElementById("cal-records").textContent =
    `${s.records} shot${s.records === 1 ? "" : "s"} recorded this run (${s.records_file}), ` +
    `${s.left_out} left out`;
  const state = {
    idle: "not calibrated yet: the start parameters are in use",
    running: "calibrating… (the robot keeps playing)",
    done: `calibrated in ${num(s.fit_seconds, 3)} s; in use: ${s.applied}`,
    failed: `calibration failed: ${s.fit_error}`,
  }[s.fit_state];
  document.getElementById("cal-state").textContent =
    s.fit_state !== "done" && s.applied ? `${state}; in use: ${s.applied}` : state;
  document.getElementById("cal-state").dataset.state = s.fit_state;
  document.getElementById("cal-fit").disabled = s.fit_state === "running";
  const body = document.getElementById("cal-values-body");
  body.replaceChildren();
  const fit = s.fit;
  if (fit) {
    for (const [path, c] of Object.entries(fit.constants)) {
      const tr = rowOf("td", [path.split(".")[1], num(c.start), num(c.value),
        spread(c, fit.target_rel)]);
      tr.dataset.key = path;
      tr.dataset.toTarget = c.observed && c.to_target !== false ? "1" : "0";
      body.appendChild(tr);
    }
    for (const [path, h] of Object.entries(fit.held || {})) {
      const tr = rowOf("td", [path.split(".")[1], num(h.value), num(h.value), "held"]);
      tr.dataset.key = path;
      tr.title = h.why;
      body.appendChild(tr);
    }
    fit.powers.forEach((c, i) => body.appendChild(rowOf("td", [`power ${i + 1} speed (m/s)`,
      num(c.start), num(c.value), spread(c, fit.target_rel)])));
    for (const [key, c] of Object.entries(fit.noise)) {
      body.appendChild(rowOf("td", [`noise ${key}`, num(c.start), num(c.value),
        num(c.sigma, 2)]));
    }
  } else {
    for (const [key, v] of Object.entries(s.current.physics)) {
      body.appendChild(rowOf("td", [key, num(v), "–", "–"]));
    }
    s.current.powers.forEach((v, i) =>
      body.appendChild(rowOf("td", [`power ${i + 1} speed (m/s)`, num(v), "–", "–"])));
  }
  const residuals = document.getElementById("cal-residuals");
  const rbody = document.getElementById("cal-residuals-body");
  rbody.replaceChildren();
  residuals.hidden = !fit;
  if (fit) {
    for (const [label, key, scale, digits] of RESIDUALS) {
      const f = (t) => (typeof t[key] === "number" ? (scale * t[key]).toFixed(digits) : "–");
      rbody.appendChild(rowOf("td", [label, f(fit.residuals_before), f(fit.residuals_after)]));
    }
  }
  const left = document.getElementById("cal-left-out");
  left.replaceChildren(...s.left_out_recent.slice(-5).map((t) => el("li", {}, `left out: ${t}`)));
}

async function calibrateNow() {
  try {
    show(await post("/api/calibration/fit"));
  } catch (err) {
    document.getElementById("cal-state").textContent =
      `${err.message}${err.body && err.body.hint ? ` — ${err.body.hint}` : ""}`;
  }
}

async function start() {
  buildCard();
  try {
    show(await getJSON("/api/calibration"));
  } catch (err) {
    document.getElementById("cal-state").textContent = err.message;
  }
  connectEvents("dashboard", (event) => {
    if (event.type === "calibration") show(event);
  });
  document.getElementById("calibration-card").dataset.ready = "1";
}

start();
