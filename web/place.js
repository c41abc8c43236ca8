// The ball-in-hand spot on a <pool-table>: a dashed ring where the person is to put the cue ball
// (the plan's "place", table frame in metres), drawn in the table's own frame so that it turns
// with the drawing on a phone, and drawn again after every render of the table. Used by the
// dashboard's game card (game.js) and the phone camera page (camera.js).

const SVG = "http://www.w3.org/2000/svg";
const SPOT_RING = 1.4; // the ring's radius, in ball radii

// Draw `place` ([x, y] m, or null for none) on `table`; returns the ring drawn, or null.
export function drawPlaceSpot(table, place) {
  const svg = table && table.querySelector("svg");
  if (!svg) return null;
  for (const old of svg.querySelectorAll(".place-spot")) old.remove();
  const geometry = table.geometry;
  if (!place || !geometry) return null;
  const spot = document.createElementNS(SVG, "circle");
  const attrs = {
    class: "place-spot", cx: place[0], cy: geometry.width - place[1],
    r: geometry.ball_radius * SPOT_RING, fill: "none", stroke: "#ffd54f",
    "stroke-width": 0.006, "stroke-dasharray": "0.012 0.008",
  };
  for (const [k, v] of Object.entries(attrs)) spot.setAttribute(k, v);
  (svg.querySelector("g.portrait") || svg).appendChild(spot);
  return spot;
}

// Keep the spot that `currentPlace()` gives drawn on `table` across its re-renders.
export function keepPlaceSpot(table, currentPlace) {
  const redraw = () => drawPlaceSpot(table, currentPlace());
  if (table) new MutationObserver(redraw).observe(table, { childList: true });
  return redraw;
}
