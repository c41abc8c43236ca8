"""The firmware on real MicroPython 1.27 (the WebAssembly port in Node.js): its checks pass.

Needs Node.js and ``firmware/mpy/node_modules`` (``make deps-node``). Missing either is a
failure with the fix in its message, never a silent skip: this is a proof of the issue.
"""

import json
import shutil
import subprocess
from pathlib import Path

MPY = Path(__file__).resolve().parents[2] / "firmware" / "mpy"
PACKAGE = MPY / "node_modules" / "@micropython" / "micropython-webassembly-pyscript"


def test_firmware_checks_pass_on_micropython():
    node = shutil.which("node")
    assert node, "Node.js is not installed: install nodejs (Debian: apt-get install nodejs npm)"
    assert PACKAGE.is_dir(), (
        "MicroPython for Node.js is missing: run `make deps-node` "
        "(or `cd firmware/mpy && npm install`)"
    )
    result = subprocess.run(
        [node, "run_checks.mjs"], cwd=MPY, capture_output=True, text=True, timeout=300
    )
    lines = [line for line in result.stdout.splitlines() if line.startswith("{")]
    assert lines, f"no summary from MicroPython:\n{result.stdout}\n{result.stderr}"
    summary = json.loads(lines[-1])
    assert summary["implementation"] == "micropython"
    assert summary["version"].startswith("1.27"), summary["version"]
    assert summary["failed"] == [], result.stdout
    assert summary["passed"] >= 18
    assert result.returncode == 0, result.stderr
