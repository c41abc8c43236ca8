// Ball ids, colours and the table geometry helpers shared by the dashboard's widgets.
// Ids (DESIGN.md): 0 cue, 1-7 solids, 8 eight ball, 9-15 stripes (colour of id - 8).

export const BALL_COLOURS = [
  "#f8f8f0", // 0 cue
  "#f2c40f", // 1 yellow
  "#1f4fbf", // 2 blue
  "#d22b2b", // 3 red
  "#6a2c91", // 4 purple
  "#f07a16", // 5 orange
  "#1d8a3c", // 6 green
  "#7a1e1e", // 7 maroon
  "#111111", // 8 black
];

export function ballColour(id) {
  return BALL_COLOURS[id <= 8 ? id : id - 8];
}

export function isStripe(id) {
  return id >= 9;
}

export function groupOf(id) {
  if (id === 0) return "cue";
  if (id === 8) return "eight";
  return id < 8 ? "solids" : "stripes";
}

// Where the cue ball touches ball `target` when sent along `angle` (the ghost ball), or null.
export function ghostBall(cue, target, angle, radius) {
  if (!cue || !target) return null;
  const ux = Math.cos(angle), uy = Math.sin(angle);
  const dx = target[0] - cue[0], dy = target[1] - cue[1];
  const along = dx * ux + dy * uy;
  const miss2 = dx * dx + dy * dy - along * along;
  const reach2 = 4 * radius * radius;
  if (along <= 0 || miss2 > reach2) return null;
  const t = along - Math.sqrt(reach2 - miss2);
  return [cue[0] + t * ux, cue[1] + t * uy];
}

export const POWER_NAMES = { 1: "soft", 2: "medium", 3: "hard" };
