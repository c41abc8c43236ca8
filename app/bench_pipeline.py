"""``poolbot bench pipeline``: button to shot frame sent, warm, on the virtual robot.

The whole server stack runs in this process exactly as ``poolbot serve`` runs it (virtual robot:
firmware on its simulated machine behind a pseudo-terminal, the bridge on real pyserial, the
synthetic camera, vision, planner), without the HTTP layer, which is not on this path. After the
warm-up (planner compiled or loaded from the persistent cache), each run presses the machine's
*take a shot* button and times, from the press:

- ``button → 55``: the firmware's debounce and flag check, the 55 over the pty, the bridge;
- ``photo``: the capture request answered by the virtual camera (render + JPEG);
- ``vision``: decode, detect, draw, the table-state file written;
- ``plan``: the planner (its own stages are printed too);
- ``send``: the shot frame written;
- ``total``: button → shot frame sent (target ≤ 2 s on the 2-core CPU: the player waits);
- ``receipt``: then the µC's 200 (not part of the total).

Between runs it waits until the shot has been played on the virtual table, so every run starts
from an idle system on a new table.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import threading
import time

from app.cli import load_params
from physics.errors import BadInput

TARGET_S = 2.0  # s, button → shot frame sent: longer and the player waits on the robot
RUN_TIMEOUT = 600.0  # s allowed for one run (a cold planner on a slow machine)
# Machine events that end a run: it struck, it ignored the shot (it came after the µC's shot
# timeout, or after cancel), or it signalled an error.
MACHINE_OUTCOMES = ("shot_executed", "shot_ignored", "error")


def register(parser) -> None:
    parser.add_argument("--runs", type=int, default=3, help="timed shot requests (default 3)")
    parser.add_argument("--seed", type=int, default=7, help="virtual robot seed (racks, noise)")


def main(args) -> int:
    from app.services import Services
    from app.settings import make_settings

    if args.runs < 1:
        raise BadInput(f"--runs {args.runs}: at least one run is needed", hint="--runs 3")
    params = load_params(args)
    with tempfile.TemporaryDirectory(prefix="poolbot-bench-") as data:
        settings = make_settings(data_dir=data, params=params, seed=args.seed)
        t0 = time.perf_counter()
        services = Services.start(settings)
        try:
            if not services.wait_warm(RUN_TIMEOUT):
                print(f"poolbot bench pipeline: planner warm-up failed: {services.planner.error}")
                return 1
            warm_s = time.perf_counter() - t0
            runs = [_one_run(services) for _ in range(args.runs)]
            _wait_idle(services)  # the last stroke ends before the stack closes
        finally:
            services.close()
    figures = _summary(runs, warm_s)
    if args.json:
        print(json.dumps(figures))
    else:
        _print(figures)
    return 0 if all(r["outcome"] == "sent" for r in runs) else 1


def _one_run(services) -> dict:
    robot, pipeline = services.robot, services.pipeline
    _wait_idle(services)
    marks: dict[str, float] = {}
    machine: dict[str, str] = {}
    done = threading.Event()
    settled = threading.Event()  # the machine struck, ignored the shot, or gave up

    def listen(event: dict) -> None:
        now = time.perf_counter()
        if event["type"] == "mcu" and event.get("message") == "request":
            marks.setdefault("request", now)
        elif event["type"] == "mcu" and event.get("message") == "shot":
            marks.setdefault("sent", now)
        elif event["type"] == "timeline" and event["timeline"]["outcome"] != "running":
            done.set()
            if event["timeline"]["outcome"] != "sent":
                settled.set()
        elif event["type"] == "robot" and event.get("event") in MACHINE_OUTCOMES:
            machine.setdefault("outcome", event["event"] + (
                f" ({event.get('reason') or event.get('code')})"
                if event["event"] != "shot_executed" else ""))
            settled.set()

    played = robot.shots_played
    services.hub.listen(listen)
    try:
        t_press = time.perf_counter()
        robot.press("shot")
        done.wait(RUN_TIMEOUT)
        settled.wait(RUN_TIMEOUT)
    finally:
        services.hub.unlisten(listen)
    tl = pipeline.timeline
    stages = tl.durations() if tl is not None else {}
    run = {
        "outcome": "sent" if "sent" in marks else (tl.outcome if tl else "no request"),
        "button_to_request": marks["request"] - t_press if "request" in marks else None,
        "photo": stages.get("photo"),
        "vision": stages.get("vision"),
        "plan": stages.get("plan"),
        "send": stages.get("sent"),
        "receipt": stages.get("receipt"),
        "total": marks["sent"] - t_press if "sent" in marks else None,
        "planner": (pipeline.last_plan or {}).get("timings", {}),
        "balls_on_table": sum(1 for b in (pipeline.last_plan or {}).get("balls", []) if b),
        "machine": machine.get("outcome", "no answer"),
    }
    if machine.get("outcome") == "shot_executed":
        robot.wait_played(played + 1, RUN_TIMEOUT)
    return run


def _wait_idle(services, timeout: float = RUN_TIMEOUT) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if services.robot.state == "idle" and services.pipeline.idle:
            return
        time.sleep(0.05)


def _summary(runs: list[dict], warm_s: float) -> dict:
    keys = ("button_to_request", "photo", "vision", "plan", "send", "total", "receipt")
    out = {"warm_up_s": warm_s, "runs": runs, "target_s": TARGET_S}
    for k in keys:
        values = [r[k] for r in runs if r[k] is not None]
        out[f"{k}_median_s"] = statistics.median(values) if values else None
        out[f"{k}_max_s"] = max(values) if values else None
    total = out["total_median_s"]
    out["target_met"] = total is not None and total <= TARGET_S
    return out


def _fmt(v) -> str:
    return "   –   " if v is None else f"{v:7.3f}"


def _print(f: dict) -> None:
    print("poolbot bench pipeline — button to shot frame sent, virtual robot, warm")
    print(f"warm-up (start → planner ready): {f['warm_up_s']:.1f} s")
    print("run  balls  button→55   photo  vision    plan    send   total receipt (s)  planner")
    for i, r in enumerate(f["runs"], 1):
        stages = " ".join(f"{k} {v:.2f}" for k, v in r["planner"].items())
        print(f"{i:3d}  {r['balls_on_table']:5d}  {_fmt(r['button_to_request'])} "
              f"{_fmt(r['photo'])} {_fmt(r['vision'])} {_fmt(r['plan'])} {_fmt(r['send'])} "
              f"{_fmt(r['total'])} {_fmt(r['receipt'])}  {r['outcome']}, machine: "
              f"{r['machine']}  {stages}")
    print(f"median     {_fmt(f['button_to_request_median_s'])} {_fmt(f['photo_median_s'])} "
          f"{_fmt(f['vision_median_s'])} {_fmt(f['plan_median_s'])} {_fmt(f['send_median_s'])} "
          f"{_fmt(f['total_median_s'])} {_fmt(f['receipt_median_s'])}")
    verdict = "met" if f["target_met"] else "NOT met"
    print(f"target ≤ {f['target_s']:.1f} s button → shot frame sent: {verdict}")
