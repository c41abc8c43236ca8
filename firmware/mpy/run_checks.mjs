// Runs the firmware checks (checks.py) on real MicroPython: the WebAssembly port in Node.js.
//
// Copies the MicroPython modules of firmware/ (all but the CPython-only host.py and bench.py)
// into MicroPython's filesystem as the package /lib/firmware, then imports checks.py and runs
// it. Prints MicroPython's output; the last line is the checks' JSON summary. Exit status 0 only
// when every check passed on MicroPython.
//
//   cd firmware/mpy && npm install && node run_checks.mjs

import { readdirSync, readFileSync } from "node:fs";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const CPYTHON_ONLY = new Set(["host.py", "bench.py"]);
const HEAP_BYTES = 64 * 1024 * 1024;

const here = dirname(fileURLToPath(import.meta.url));
const firmwareDir = join(here, "..");

let loadMicroPython;
try {
  ({ loadMicroPython } = await import("@micropython/micropython-webassembly-pyscript"));
} catch (err) {
  console.error("MicroPython for Node.js is not installed: run `make deps-node` " +
    "(or `cd firmware/mpy && npm install`). " + err.message);
  process.exit(3);
}

const lines = [];
const mp = await loadMicroPython({
  heapsize: HEAP_BYTES,
  stdout: (line) => { lines.push(line); console.log(line); },
  stderr: (line) => { lines.push(line); console.error(line); },
});

for (const dir of ["/lib", "/lib/firmware"]) {
  try { mp.FS.mkdir(dir); } catch (err) { /* exists */ }
}
for (const name of readdirSync(firmwareDir)) {
  if (name.endsWith(".py") && !CPYTHON_ONLY.has(name)) {
    mp.FS.writeFile(`/lib/firmware/${name}`, readFileSync(join(firmwareDir, name), "utf8"));
  }
}
mp.FS.writeFile("/lib/checks.py", readFileSync(join(here, "checks.py"), "utf8"));

try {
  mp.runPython("import checks\nchecks.main()");
} catch (err) {
  console.error("MicroPython raised: " + err.message);
  process.exit(1);
}

let summary = null;
for (const line of lines.slice().reverse()) {
  if (line.startsWith("{")) { summary = JSON.parse(line); break; }
}
if (!summary || summary.implementation !== "micropython") {
  console.error("no summary from MicroPython");
  process.exit(1);
}
process.exit(summary.failed.length === 0 && summary.passed > 0 ? 0 : 1);
