"""``poolbot bench firmware``: the worst-case machine motion and the step rates it needs.

The worst case of seed §10.1: the striker travels corner to corner of the reachable area (both
axes their full range) while turning 180°, then strikes at full power. The figure is measured on
the simulated machine with the fake clock — the µC program itself issues every step, so the time
is that of the real step schedule — and compared with the seed's 20 s motion budget. Also
printed: the analytic duration of the planned profile, the peak step rate of each axis, and how
many steps per second of wall time this PC's CPython runs the firmware and simulated machine
(a board must sustain at least the peak total step rate). Then board noise: 100,000 bytes of
55 and of random bytes at line rate through the PC end of the link (``firmware.link.PcLink``),
on v1 and once v2 is agreed: the requests and receipts they cause per second, whether the link
reads as noisy, and how fast the PC parses noise.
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


LINE_RATE = 11520  # bytes/s of a 115200 8N1 link
NOISE_BYTES = 100_000


def noise_figures(n_bytes: int = NOISE_BYTES, seed: int = 1) -> dict:
    """The PC end of the link under board noise arriving at line rate: what reaches the
    application (requests, receipts written back) per second, on v1 and once v2 is agreed.

    Noises: ``n_bytes`` of 55 (a shot-request byte stuck on the line) and random bytes; events
    are the accepted requests plus the receipts written, what the bridge publishes. On v2 a
    board (``firmware.link``) is on the line too and answers the PC's hellos and probes.
    """
    import random

    from firmware.link import ROLE_MCU, Link, PcLink

    rng = random.Random(seed)
    noises = {"55": b"\x37" * n_bytes, "random": bytes(rng.randrange(256) for _ in range(n_bytes))}
    duration = n_bytes / LINE_RATE
    out = {"noise_bytes": n_bytes, "noise_duration_s": round(duration, 3)}
    chunk = 64
    for name, noise in noises.items():
        for version in (1, 2):
            to_board, from_board = [], []
            pc = PcLink(to_board.append)
            board = Link(ROLE_MCU, from_board.append, v2=version == 2)
            board.start()
            pc.start()
            for _ in range(3):  # the hellos cross; on v2 one request makes the PC agree
                pc.receive(b"".join(from_board), 0)
                from_board.clear()
                board.receive(b"".join(to_board), 0)
                to_board.clear()
            if version == 2:
                board.request()
                pc.receive(b"".join(from_board), 0)
                from_board.clear()
                board.receive(b"".join(to_board), 0)
                to_board.clear()
            start = 10 * pc.request_cooldown_us  # past the cooldown of that request
            requests = receipts = pc.requests = 0
            wall = time.perf_counter()
            for i in range(0, n_bytes, chunk):
                now = start + int(i * 1e6 / LINE_RATE)
                requests += len(pc.receive(b"".join(from_board) + noise[i : i + chunk], now))
                from_board.clear()
                receipts += sum(1 for frame in to_board if _is_receipt(frame))
                board.receive(b"".join(to_board), now)  # probes are answered
                to_board.clear()
            wall = time.perf_counter() - wall
            out[f"noise_{name}_v{version}"] = {
                "requests": requests,
                "receipts": receipts,
                "events_per_s": round((requests + receipts) / duration, 2),
                "noisy": pc.noisy(start + int(duration * 1e6)),
                "protocol_after": pc.version,
                "parse_bytes_per_s": round(n_bytes / wall) if wall > 0 else None,
            }
    return out


def _is_receipt(frame: bytes) -> bool:
    from firmware import protocol

    v2 = frame[:1] == bytes([protocol.V2_START]) and frame[3:4] == bytes([protocol.TYPE_RECEIPT])
    return frame == protocol.RECEIPT_BYTES or v2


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
    figures.update(noise_figures())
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
    print(
        f"board noise: {figures['noise_bytes']:,} bytes at 115200 baud "
        f"({figures['noise_duration_s']:.1f} s) into the PC end of the link"
    )
    for name, label in (("55", "bytes of 55"), ("random", "random bytes")):
        for version in (1, 2):
            n = figures[f"noise_{name}_v{version}"]
            print(
                f"  {label:<13} v{version}: {n['requests']} requests, {n['receipts']} receipts "
                f"= {n['events_per_s']:.2f} events/s; noisy link: "
                + ("yes" if n["noisy"] else "no")
                + f"; v{n['protocol_after']} after; parsed at {n['parse_bytes_per_s']:,} bytes/s"
            )
    if "micropython_step_rate" in figures:
        print(
            f"  MicroPython {figures['micropython_version']} (WebAssembly, Node.js): "
            f"{figures['micropython_checks_passed']} checks passed, "
            f"{figures['micropython_checks_failed']} failed, "
            f"{figures['micropython_step_rate']} steps/s (firmware + sim)"
        )
    return 0
