"""``poolbot bench load``: the server under load and faults (issue 15), over real HTTP.

The whole server runs in this process as ``poolbot serve`` runs it (virtual robot, bridge,
camera, vision, planner, uvicorn on 127.0.0.1 on a free port), with its run store on a
:class:`app.server.storage.FaultyDisk` that the benchmark can fill. It prints:

- **cancel latency under queued plans**: the server warms its planner as ``poolbot serve`` does
  (while it compiles, *cancel* is pressed ``--cancels`` times too: the "during the warm-up"
  figures), then ``--plans`` (default 100) table-state plans are posted at once and kept in hand
  (the admission bound is raised to admit them all); once every one of them waits on the heavy
  executor, *cancel* is pressed ``--cancels`` times over HTTP, then the emergency *stop* as
  often; p50 / p99 of the answer time (target p99 ≤ 100 ms), and the same for ``/api/status``.
  The presses come from a separate process, as a browser's do (a client thread in this process
  would wait for the same interpreter lock as the server it measures). With the default bound
  (16) the plans past it get 429 at once: how many is printed too.
- **memory at the peak of a burst of uploads**: ``--uploads`` (default 8) photos of
  ``--upload-mp`` megapixels (default 40) posted to ``/api/detect`` at once; the process's
  resident memory sampled every 10 ms, before and at the peak (target ≤ 1.5 GB).
- **recovery after a full disk**: the disk is made full (writes fail with ENOSPC), a shot is
  pressed and played (the robot keeps playing), then the disk is freed; seconds until the status
  says the storage is ``ok`` again, without a restart (target ≤ 5 s).
- **events per second of board noise**: ``--noise-s`` seconds of random bytes, then of the shot
  request byte (55 decimal), written by a fake board into a pty link whose other end the µC
  bridge reads, as the bridge is on this branch (not modified here): events per second and
  event-log bytes per second (the log itself is bounded by the store's rotation).

Figures measured on a loaded machine are figures under load.
"""

from __future__ import annotations

import errno
import json
import os
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

from app.server.admission import DEFAULT_LIMIT
from physics.errors import BadInput

CANCEL_TARGET_S = 0.100  # p99 of a cancel answered under queued plans
RECOVER_TARGET_S = 5.0  # full disk freed → storage ok
MEMORY_TARGET_B = 1.5e9  # resident memory at the peak of the upload burst
START_WAIT = 60.0  # s for uvicorn to listen, plans to be in hand, ...
PLAY_WAIT = 600.0  # s for a shot to be played with the disk full (a cold planner compiles)
SPARSE_TABLE = [[0.5, 0.46], [1.2, 0.5], [1.4, 0.3], [1.0, 0.7]] + [None] * 12
SAMPLE_S = 0.01  # memory sampling period
PRESS_GAP_S = 0.02  # s between two presses of the presser
# The presser: a separate process (as a browser is) that presses a control route N times and
# times each answer, then GET /api/status after each press; prints {"press": [s], "status": [s]}.
PRESSER = """
import json, sys, time
import httpx
base, route, n, gap = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
press, status, codes = [], [], []
with httpx.Client(base_url=base, timeout=600) as c:
    c.get("/api/status")
    for _ in range(n):
        t0 = time.perf_counter()
        codes.append(c.post(route).status_code)
        press.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        c.get("/api/status")
        status.append(time.perf_counter() - t0)
        time.sleep(gap)
print(json.dumps({"press": press, "status": status, "codes": codes}))
"""


def register(parser) -> None:
    parser.add_argument("--plans", type=int, default=100, help="plans queued (default 100)")
    parser.add_argument("--cancels", type=int, default=50, help="cancels timed (default 50)")
    parser.add_argument("--uploads", type=int, default=8, help="uploads at once (default 8)")
    parser.add_argument("--upload-mp", type=float, default=40.0,
                        help="megapixels of each upload (default 40)")
    parser.add_argument("--noise-s", type=float, default=2.0,
                        help="seconds of each kind of board noise (default 2)")
    parser.add_argument("--skip-shot", action="store_true",
                        help="do not play a shot with the disk full (no planner compile)")


def main(args) -> int:
    import httpx
    import uvicorn

    from app.server.app import create_app
    from app.server.services import Services
    from app.server.settings import make_settings
    from app.server.storage import FaultyDisk
    from physics.params import Params

    if args.plans < 1 or args.cancels < 1 or args.uploads < 1:
        raise BadInput("--plans, --cancels and --uploads need at least 1",
                       hint="poolbot bench load --plans 100 --cancels 50 --uploads 8")
    params = Params.from_args(args)
    figures: dict = {}
    with tempfile.TemporaryDirectory(prefix="poolbot-bench-load-") as data:
        disk = FaultyDisk()
        settings = make_settings(data_dir=data, params=params, plan_queue=args.plans + 8,
                                 warm_planner=True, seed=3)
        services = Services.start(settings, disk)
        port = _free_port()
        server = uvicorn.Server(uvicorn.Config(create_app(services=services), host="127.0.0.1",
                                               port=port, log_level="warning"))
        thread = threading.Thread(target=server.run, name="uvicorn", daemon=True)
        thread.start()
        base = f"http://127.0.0.1:{port}"
        try:
            _wait(lambda: server.started, "the server did not start")
            with httpx.Client(base_url=base, timeout=PLAY_WAIT) as client:
                figures["warmup"] = _cancel_while_warming(base, services, args)
                figures["cancel"] = _cancel_under_plans(base, client, services, args)
                figures["disk"] = _full_disk(client, services, disk, args)
                figures["memory"] = _upload_burst(client, services, args)
        finally:
            services.admission.close()  # the queued plans are dropped, not run
            server.should_exit = True
            thread.join(START_WAIT)
            services.close()
    figures["noise"] = _board_noise(params, args.noise_s)
    if args.json:
        print(json.dumps(figures))
    else:
        _print(figures)
    ok = (figures["cancel"]["cancel_p99_s"] <= CANCEL_TARGET_S
          and figures["cancel"]["stop_p99_s"] <= CANCEL_TARGET_S
          and figures["disk"]["recover_s"] is not None
          and figures["disk"]["recover_s"] <= RECOVER_TARGET_S
          and figures["memory"]["peak_rss_b"] <= MEMORY_TARGET_B)
    return 0 if ok else 1


# -- the phases ------------------------------------------------------------------------------------
def _upload_burst(client, services, args) -> dict:
    import cv2
    import numpy as np

    photo = cv2.imdecode(np.frombuffer(services.robot.photo(), np.uint8), cv2.IMREAD_COLOR)
    h, w = photo.shape[:2]
    scale = (args.upload_mp * 1e6 / (w * h)) ** 0.5
    big = cv2.resize(photo, (int(w * scale), int(h * scale)), interpolation=cv2.INTER_LINEAR)
    ok, buf = cv2.imencode(".jpg", big, [cv2.IMWRITE_JPEG_QUALITY, 85])
    upload = buf.tobytes()
    del big, photo, buf
    before = _rss()
    peak = [before]
    done = threading.Event()

    def sample():
        while not done.is_set():
            peak[0] = max(peak[0], _rss())
            time.sleep(SAMPLE_S)

    statuses: list[int] = []

    def post():
        r = client.post("/api/detect", content=upload, headers={"content-type": "image/jpeg"})
        statuses.append(r.status_code)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    t0 = time.perf_counter()
    posts = [threading.Thread(target=post) for _ in range(args.uploads)]
    for t in posts:
        t.start()
    for t in posts:
        t.join(PLAY_WAIT)
    seconds = time.perf_counter() - t0
    done.set()
    sampler.join()
    return {"uploads": args.uploads, "megapixels": round(big_mp(upload), 1),
            "upload_mb": len(upload) / 1e6, "rss_before_b": before, "peak_rss_b": peak[0],
            "seconds": seconds, "statuses": sorted(statuses)}


def big_mp(jpeg: bytes) -> float:
    from vision.pipeline import _header_size

    w, h = _header_size(jpeg)
    return w * h / 1e6


def _press(base: str, route: str, n: int) -> dict:
    """``n`` presses of ``route`` from a separate process: their answer times, and those of
    ``/api/status`` after each."""
    done = subprocess.run([sys.executable, "-c", PRESSER, base, route, str(n), str(PRESS_GAP_S)],
                          capture_output=True, text=True, timeout=PLAY_WAIT)
    if done.returncode != 0:
        raise RuntimeError(f"the presser failed: {done.stderr.strip()[-500:]}")
    out = json.loads(done.stdout.strip().splitlines()[-1])
    if any(code != 200 for code in out["codes"]):
        raise RuntimeError(f"{route} was refused: {sorted(set(out['codes']))}")
    return out


def _cancel_while_warming(base, services, args) -> dict:
    """Cancels pressed while the planner compiles (or loads from the cache) at start."""
    out = _press(base, "/api/robot/cancel", args.cancels)
    warming = services.planner.state in ("cold", "warming")
    if not services.wait_warm(PLAY_WAIT):
        raise RuntimeError(f"the planner did not warm up: {services.planner.error}")
    c = out["press"]
    return {"cancels": len(c), "cancel_p50_s": _pct(c, 50), "cancel_p99_s": _pct(c, 99),
            "cancel_max_s": max(c), "still_warming_after": warming,
            "warm_s": services.planner.warm_seconds}


def _cancel_under_plans(base, client, services, args) -> dict:
    import httpx

    answers: list[int] = []

    def post_plan():
        try:
            with httpx.Client(base_url=base, timeout=PLAY_WAIT) as c:
                answers.append(c.post("/api/plan", json={"balls": SPARSE_TABLE}).status_code)
        except httpx.HTTPError:
            answers.append(0)  # dropped at the end of the benchmark

    plans = [threading.Thread(target=post_plan, daemon=True) for _ in range(args.plans)]
    for t in plans:
        t.start()
    _wait(lambda: services.admission.in_hand >= args.plans, "the plans were not all in hand")
    # Queued: every plan waits on (or runs in) the heavy executor, none is still being read.
    _wait(lambda: services.admission.queued >= args.plans, "the plans did not all queue")
    pressed = _press(base, "/api/robot/cancel", args.cancels)
    cancels, statuses = pressed["press"], pressed["status"]
    stops = _press(base, "/api/robot/stop", args.cancels)["press"]
    in_hand = services.admission.in_hand
    # The default bound (or the plans in hand, if fewer): what a burst past it gets.
    services.admission.limit = min(DEFAULT_LIMIT, max(1, in_hand))
    refused = sum(client.post("/api/plan", json={"balls": SPARSE_TABLE}).status_code == 429
                  for _ in range(10))
    return {"plans_in_hand": in_hand, "plan_answers": sorted(set(answers)),
            "cancels": len(cancels),
            "cancel_p50_s": _pct(cancels, 50), "cancel_p99_s": _pct(cancels, 99),
            "cancel_first_s": cancels[0], "cancel_max_s": max(cancels),
            "cancels_over_target": sum(c > CANCEL_TARGET_S for c in cancels),
            "stop_p50_s": _pct(stops, 50), "stop_p99_s": _pct(stops, 99),
            "stop_max_s": max(stops),
            "status_p50_s": _pct(statuses, 50), "status_p99_s": _pct(statuses, 99),
            "refused_past_default_bound": refused, "tried_past_default_bound": 10}


def _full_disk(client, services, disk, args) -> dict:
    services.admission.drop_waiting()  # the shot below must not wait for 100 plans
    _wait(lambda: services.robot.state == "idle", "the machine did not come back to idle")
    disk.error = errno.ENOSPC
    services.hub.publish("bench", detail="the data disk is full from now on")
    full_state = client.get("/api/status").json()["storage"]["state"]
    played = None
    if not args.skip_shot:
        outcome: list[str] = []
        done = threading.Event()

        def on_event(e):
            tl = e.get("timeline") if e["type"] == "timeline" else None
            if tl and tl["outcome"] != "running":
                outcome.append(tl["outcome"])
                done.set()

        services.hub.listen(on_event)
        while not done.is_set() and services.robot.state == "idle":
            client.post("/api/robot/shot")
            done.wait(3.0)  # a press the machine missed is pressed again
        done.wait(PLAY_WAIT)
        services.hub.unlisten(on_event)
        played = outcome[0] if outcome else "no answer"
    disk.error = None
    t0 = time.perf_counter()
    recover = None
    while time.perf_counter() - t0 < 2 * RECOVER_TARGET_S + 5:
        status = client.get("/api/status").json()
        if status["storage"]["state"] == "ok":
            recover = time.perf_counter() - t0
            break
        time.sleep(0.05)
    return {"state_while_full": full_state, "shot_while_full": played, "recover_s": recover,
            "busy_after": client.get("/api/status").json()["busy"]}


def _board_noise(params, seconds: float) -> dict:
    import serial

    from app.robot.bridge import MicroBridge
    from app.server.events import EventHub
    from app.server.storage import RunStore
    from firmware import protocol
    from firmware.host import PtyLink

    out = {}
    with tempfile.TemporaryDirectory(prefix="poolbot-bench-noise-") as data:
        for kind in ("random", "55"):
            store = RunStore(data)
            hub = EventHub(log=store.log_event)
            link = PtyLink()
            bridge = MicroBridge(link.paths[1], hub, params)
            bridge.start()
            board = serial.serial_for_url(link.paths[0], baudrate=params.serial.baudrate,
                                          timeout=0)
            rng = random.Random(5)
            sent = 0
            stop = threading.Event()

            def drain(port=board, stop=stop):  # the bridge's receipts must not fill the pty
                while not stop.is_set():
                    port.read(4096) or time.sleep(0.005)

            drainer = threading.Thread(target=drain, daemon=True)
            drainer.start()
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                chunk = bytes(rng.getrandbits(8) for _ in range(256)) if kind == "random" \
                    else protocol.REQUEST_BYTES * 256  # fmt: skip
                board.write(chunk)
                sent += len(chunk)
                time.sleep(0.002)
            time.sleep(0.2)
            elapsed = time.perf_counter() - t0
            events = hub.published
            stop.set()
            drainer.join(5)
            store.close()
            log_bytes = sum(p.stat().st_size for p in store.root.glob("events*.jsonl"))
            bridge.close()
            board.close()
            link.close()
            out[kind] = {"bytes_sent": sent, "events_per_s": events / elapsed,
                         "log_bytes_per_s": log_bytes / elapsed}
    return out


# -- helpers ---------------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(condition, what: str, timeout: float = START_WAIT) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(what)
        time.sleep(0.01)


def _rss() -> int:
    with open(f"/proc/{os.getpid()}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def _pct(values: list[float], q: float) -> float:
    if len(values) == 1:
        return values[0]
    return statistics.quantiles(values, n=100, method="inclusive")[min(98, int(q) - 1)]


def _print(f: dict) -> None:
    c, m, d, n, w = f["cancel"], f["memory"], f["disk"], f["noise"], f["warmup"]
    ms = 1000
    print("poolbot bench load — the server under load and faults, HTTP on 127.0.0.1")
    print(f"cancel while the planner warms up ({w['cancels']} cancels"
          + ("" if w["still_warming_after"] else ", the warm-up ended first")
          + f"; warm-up {w['warm_s'] or 0:.1f} s): p50 {w['cancel_p50_s'] * ms:.1f} ms, "
          f"p99 {w['cancel_p99_s'] * ms:.1f} ms, max {w['cancel_max_s'] * ms:.1f} ms")
    print(f"cancel under {c['plans_in_hand']} plans in hand ({c['cancels']} cancels): "
          f"p50 {c['cancel_p50_s'] * ms:.1f} ms, p99 {c['cancel_p99_s'] * ms:.1f} ms "
          f"(target p99 ≤ {CANCEL_TARGET_S * ms:.0f} ms: "
          f"{'met' if c['cancel_p99_s'] <= CANCEL_TARGET_S else 'MISSED'})")
    print(f"  first {c['cancel_first_s'] * ms:.1f} ms, max {c['cancel_max_s'] * ms:.1f} ms, "
          f"{c['cancels_over_target']} over {CANCEL_TARGET_S * ms:.0f} ms")
    print(f"emergency stop under the same load: p50 {c['stop_p50_s'] * ms:.1f} ms, "
          f"p99 {c['stop_p99_s'] * ms:.1f} ms, max {c['stop_max_s'] * ms:.1f} ms "
          f"(target p99 ≤ {CANCEL_TARGET_S * ms:.0f} ms: "
          f"{'met' if c['stop_p99_s'] <= CANCEL_TARGET_S else 'MISSED'})")
    print(f"status under the same load: p50 {c['status_p50_s'] * ms:.1f} ms, "
          f"p99 {c['status_p99_s'] * ms:.1f} ms")
    print(f"past the bound: {c['refused_past_default_bound']} of "
          f"{c['tried_past_default_bound']} plans refused with 429 + Retry-After")
    print(f"burst of {m['uploads']} uploads of {m['megapixels']} MP ({m['upload_mb']:.1f} MB "
          f"JPEG): memory {m['rss_before_b'] / 1e9:.2f} GB before, peak "
          f"{m['peak_rss_b'] / 1e9:.2f} GB (target ≤ {MEMORY_TARGET_B / 1e9:.1f} GB: "
          f"{'met' if m['peak_rss_b'] <= MEMORY_TARGET_B else 'MISSED'}); answers "
          f"{m['statuses']} in {m['seconds']:.1f} s")
    rec = d["recover_s"]
    print(f"full disk: storage '{d['state_while_full']}', shot while full: "
          f"{d['shot_while_full'] or 'skipped'}; recovered "
          + (f"{rec:.2f} s after the disk was freed" if rec is not None else "NEVER")
          + f" (target ≤ {RECOVER_TARGET_S:.0f} s), busy after: {d['busy_after']}")
    for kind, v in n.items():
        print(f"board noise ({kind}, {v['bytes_sent']} bytes): {v['events_per_s']:.0f} "
              f"events/s, event log {v['log_bytes_per_s'] / 1e3:.1f} kB/s")
