// The game against a person on the dashboard: a card with the game's state (whose turn, the
// groups, ball in hand, the called pocket, the result and the score) and the user's controls
// (new game and who breaks, the robot's group, whose turn, "I fouled: ball in hand", end of
// game), the ball-in-hand spot drawn on <pool-table>, and take shot guarded by the turn: off
// the robot's turn a press asks for confirmation. State from GET /api/game and "game" events.

import { connectEvents, getJSON, post } from "./api.js";
import { keepPlaceSpot } from "./place.js";

const GROUPS = ["open", "solids", "stripes"];

const game = { state: null };

function el(tag, attrs = {}, text = "") {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (text) node.textContent = text;
  return node;
}

function buildCard() {
  const card = el("section", { class: "card game-card", id: "game-card" });
  card.appendChild(el("h2", {}, "Game"));
  card.appendChild(el("p", { id: "game-turn", class: "game-turn" }, "–"));
  card.appendChild(el("p", { id: "game-groups", class: "muted" }));
  card.appendChild(el("p", { id: "game-in-hand", class: "muted" }));
  card.appendChild(el("p", { id: "game-called", class: "muted" }));
  card.appendChild(el("p", { id: "game-result", class: "game-result", hidden: "" }));
  card.appendChild(el("p", { id: "game-score", class: "muted" }));
  const buttons = el("div", { class: "buttons" });
  const add = (id, text, onClick, cls = "") => {
    const b = el("button", { id, type: "button", class: cls }, text);
    b.addEventListener("click", onClick);
    buttons.appendChild(b);
  };
  add("game-take-shot", "take shot (game)", () => takeShot(), "primary");
  add("game-fouled", "I fouled: ball in hand", () => control("ball-in-hand", { player: "robot" }));
  add("game-break-scratch", "I scratched on the break", () =>
    control("ball-in-hand", { player: "robot", kitchen: true }));
  add("game-turn-robot", "robot's turn", () => control("turn", { player: "robot" }));
  add("game-turn-opponent", "my turn", () => control("turn", { player: "opponent" }));
  add("game-new-robot", "new game: robot breaks", () => control("new", { breaker: "robot" }));
  add("game-new-opponent", "new game: I break", () => control("new", { breaker: "opponent" }));
  add("game-won", "robot won", () => control("end", { result: "won" }));
  add("game-lost", "robot lost", () => control("end", { result: "lost" }));
  card.appendChild(buttons);
  const label = el("label", {}, "robot's group ");
  const select = el("select", { id: "game-group" });
  for (const g of GROUPS) select.appendChild(el("option", { value: g }, g));
  select.addEventListener("change", () => control("group", { group: select.value }));
  label.appendChild(select);
  card.appendChild(label);
  card.appendChild(el("p", { id: "game-error", class: "muted" }));
  const main = document.querySelector("main");
  main.insertBefore(card, main.children[1] || null);
}

function show(state) {
  if (!state) return;
  // An answer can leave the server before a change its event already brought: keep the newest.
  if (game.state && state.version !== undefined && state.version < game.state.version) return;
  game.state = state;
  const turn = state.over ? "game over" : state.turn === "robot" ? "robot's turn" : "your turn";
  document.getElementById("game-turn").textContent = `game ${state.game}: ${turn}`;
  document.getElementById("game-turn").dataset.turn = state.turn;
  document.getElementById("game-groups").textContent = state.group === "open"
    ? "open table" : `robot: ${state.group} · you: ${state.opponent_group}`;
  document.getElementById("game-group").value = state.group;
  const inHand = document.getElementById("game-in-hand");
  inHand.textContent = state.ball_in_hand
    ? `ball in hand: ${state.ball_in_hand === "robot" ? "robot" : "you"}`
      + (state.kitchen ? " (behind the head string)" : "")
      + (state.place ? ` · place the cue ball at (${state.place[0].toFixed(3)}, `
        + `${state.place[1].toFixed(3)}) m` : "")
    : "";
  const called = document.getElementById("game-called");
  called.textContent = state.called_pocket !== null && state.called_pocket !== undefined
    ? `eight called in pocket ${state.called_pocket}` : "";
  const result = document.getElementById("game-result");
  result.hidden = !state.over;
  result.textContent = state.over
    ? `the robot ${state.result}${state.reason ? ` (${state.reason})` : ""}` : "";
  result.dataset.result = state.result || "";
  document.getElementById("game-score").textContent =
    `score: robot ${state.score.robot} – you ${state.score.opponent}`;
  drawSpot();
}

// The ball-in-hand spot on <pool-table>, redrawn after every render of the table.
let drawSpot = () => {};

function showError(err) {
  document.getElementById("game-error").textContent =
    `${err.message}${err.body && err.body.hint ? ` — ${err.body.hint}` : ""}`;
}

async function control(action, body) {
  try {
    document.getElementById("game-error").textContent = "";
    show(await post(`/api/game/${action}`, body));
  } catch (err) {
    showError(err);
  }
}

// Take shot: on the robot's turn at once; off it, only once the user confirms.
async function takeShot() {
  const s = game.state;
  let confirmed = false;
  if (s && !s.over && s.turn !== "robot") {
    if (!window.confirm(`It is your turn, not the robot's. Let the robot shoot anyway?`)) return;
    confirmed = true;
  }
  try {
    document.getElementById("game-error").textContent = "";
    const answer = await post("/api/game/take-shot", { confirm: confirmed });
    show(answer.game);
  } catch (err) {
    showError(err);
  }
}

// The dashboard's own take-shot button goes through the same turn check.
function guardShotButton() {
  document.addEventListener("click", (ev) => {
    const button = ev.target.closest && ev.target.closest("#btn-shot");
    const s = game.state;
    if (!button || !s || s.turn === "robot" || s.over) return;
    ev.stopImmediatePropagation();
    ev.preventDefault();
    takeShot();
  }, true);
}

async function start() {
  buildCard();
  guardShotButton();
  const table = document.getElementById("table");
  drawSpot = keepPlaceSpot(table, () => game.state && game.state.place);
  connectEvents("dashboard", (event) => {
    if (event.type === "game") show(event.game);
    else if (event.type === "hello" && event.status && event.status.match) {
      game.state = null; // a (re)connected stream: the server may have restarted its count
      show(event.status.match);
    }
    else if (event.type === "plan" && event.plan && event.plan.called_pocket !== undefined) {
      getJSON("/api/game").then(show).catch(() => {});
    }
  });
  try {
    show(await getJSON("/api/game"));
  } catch (err) {
    showError(err);
  }
  document.body.dataset.gameReady = "1";
}

start();
