"""``poolbot bench firmware``: the worst-case machine motion and the step rates it needs.

The worst case of seed §10.1: the striker travels corner to corner of the reachable area (both
axes their full range) while turning 180°, then strikes at full power. The figure is measured on
the simulated machine with the fake clock — the µC program itself issues every step, so the time
is that of the real step schedule — and compared with the seed's 20 s motion budget. Also
printed: the analytic duration of the planned profile, the peak step rate of each axis, and how
many steps per second of wall time this PC's CPython runs the firmware and simulated machine
(a board must sustain at least the peak total step rate).
"""

from __future__ import annotations

import json
import math
import time

MOTION_BUDGET_S = 20.0  # seed §10.1


def register(parser) -> None:
    parser.add_argument(
        "--micropython",
        action="store_true",
        help="also run the firmware checks on MicroPython (Node.js) and report its step rate",
    )


def micropython_figures() -> dict:
    """Run ``firmware/mpy/run_checks.mjs``: MicroPython's check results and step rate."""
    import shutil
    import subprocess
    from pathlib import Path

    from physics.errors import BadInput

    mpy = Path(__file__).resolve().parent / "mpy"
    node = shutil.which("node")
    if not node or not (mpy / "node_modules").is_dir():
        raise BadInput("MicroPython for Node.js is not installed", hint="run `make deps-node`")
    result = subprocess.run(
        [node, "run_checks.mjs"], cwd=mpy, capture_output=True, text=True, timeout=600
    )
    lines = [line for line in result.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise RuntimeError(f"no summary from MicroPython: {result.stderr[-500:]}")
    summary = json.loads(lines[-1])
    return {
        "micropython_version": summary["version"],
        "micropython_checks_passed": summary["passed"],
        "micropython_checks_failed": len(summary["failed"]),
        "micropython_step_rate": summary["step_rate"],
    }


def measure(config) -> dict:
    """Figures of the worst-case shot on the simulated machine with this firmware config."""
    from firmware import protocol, sim
    from firmware.motion import Move

    far = (config.x_range[1], config.y_range[1], math.pi)
    shot = protocol.Shot(far[0], far[1], far[2], 3)
    events = []
    controller, machine, link, clock = sim.build(
        config=config,
        peer=sim.ScriptedPC(shot=shot),
        emit=lambda kind, data: events.append((kind, data)),
    )
    controller.start()  # starts at home: the low corner, angle 0
    machine.press("shot")
    wall = time.perf_counter()
    controller.run_until(lambda: bool(machine.strikes()), 120_000_000)
    wall = time.perf_counter() - wall
    steps = [e for e in machine.recording.entries if e[1].startswith("step_") and e[2]]
    if not steps or not machine.strikes():
        raise RuntimeError("the worst-case shot was not executed on the simulated machine")
    motion_s = (steps[-1][0] - steps[0][0]) / 1e6
    strike_s = machine.strikes()[0][1] / 1e6
    start_exec = next(d["t"] for k, d in events if k == "state" and d["state"] == "executing")
    done = next(d["t"] for k, d in events if k == "shot_executed")
    plan = Move(config.to_steps(*far), config.max_rate, config.max_accel)
    rates = plan.peak_rates()
    x, y, angle = machine.pose()
    return {
        "worst_case_motion_s": round(motion_s, 4),
        "planned_motion_s": round(plan.duration, 4),
        "strike_s": round(strike_s, 4),
        "shot_execution_s": round(done - start_exec, 4),
        "motion_budget_s": MOTION_BUDGET_S,
        "within_budget": motion_s + strike_s <= MOTION_BUDGET_S,
        "steps": len(steps),
        "peak_step_rate": {
            "x": round(rates[0]),
            "y": round(rates[1]),
            "rotation": round(rates[2]),
            "total": round(sum(rates)),
        },
        "host_step_rate": round(len(steps) / wall) if wall > 0 else None,
        "final_pose_error_m": round(math.hypot(x - far[0], y - far[1]), 6),
        "final_angle_error_rad": round(abs(angle - far[2]), 6),
    }


def main(args) -> int:
    from firmware.host import config_from_params
    from physics.params import Params

    config = config_from_params(Params.from_args(args))
    figures = measure(config)
    if getattr(args, "micropython", False):
        figures.update(micropython_figures())
    if getattr(args, "json", False):
        print(json.dumps(figures))
        return 0
    r = figures["peak_step_rate"]
    print("worst case: corner to corner of the reachable area + 180° turn, then a power-3 strike")
    print(
        f"  motion           {figures['worst_case_motion_s']:.3f} s "
        f"(planned {figures['planned_motion_s']:.3f} s)"
    )
    print(f"  strike pulse     {figures['strike_s']:.3f} s")
    print(
        f"  budget           {figures['motion_budget_s']:.0f} s (seed §10.1): "
        + ("within" if figures["within_budget"] else "EXCEEDED")
    )
    print(
        f"  peak step rate   x {r['x']} / y {r['y']} / rotation {r['rotation']} "
        f"= {r['total']} steps/s"
    )
    print(f"  steps            {figures['steps']}")
    print(f"  host step rate   {figures['host_step_rate']} steps/s (CPython, firmware + sim)")
    if "micropython_step_rate" in figures:
        print(
            f"  MicroPython {figures['micropython_version']} (WebAssembly, Node.js): "
            f"{figures['micropython_checks_passed']} checks passed, "
            f"{figures['micropython_checks_failed']} failed, "
            f"{figures['micropython_step_rate']} steps/s (firmware + sim)"
        )
    return 0
