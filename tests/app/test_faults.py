"""Faults never stop the robot (issue 15): a full or read-only disk through an injectable store,
a stuck or dead pipeline worker, a shot cancelled while its plan was slow, a burst of "new rack"
presses, and retention of the data folder."""

from __future__ import annotations

import errno
import json
import os
import threading
import time

import numpy as np
import pytest

from app.robot.camera import CameraHub
from app.server.events import EventHub
from app.server.pipeline import Pipeline, Request
from app.server.storage import Disk, FaultyDisk, Retention, RunStore, slim_plan
from app.server.watchdog import Watchdog
from physics.params import Params

WAIT = 30.0  # s: generous liveness bound for threads in these tests (never a timing target)
RECOVER_LIMIT = 5.0  # s: the target for recovering after the disk is freed


def no_tmp_left(root):
    return [p.name for p in root.iterdir() if p.name.endswith(".tmp")]


def test_a_full_disk_is_a_state_not_an_exception(tmp_path):
    disk = FaultyDisk(errno.ENOSPC)
    store = RunStore(tmp_path, disk=disk)
    changes = []
    store.on_health = lambda h: changes.append(h.state)
    assert store.save_photo("0001-mcu", b"\xff\xd8jpeg") is None
    assert store.save_json("0001-mcu", "plan", {"shot": None}) is None
    store.log_event({"type": "a", "n": 1})
    store.log_event({"type": "b", "n": 2})
    assert no_tmp_left(store.root) == []
    assert store.health.state == "full"
    assert store.health.detail == "data disk full: photos are not being kept"
    assert changes == ["full"] and store.health.failed_writes >= 3
    assert not store.retry()
    disk.error = None  # space freed
    assert store.retry() and store.ok and changes == ["full", "ok"]
    lines = (store.root / "events.jsonl").read_text().splitlines()
    assert [json.loads(line)["type"] for line in lines] == ["a", "b"]  # kept, in order
    assert store.save_photo("0002-mcu", b"\xff\xd8jpeg") is not None


def test_a_read_only_folder_and_other_faults_have_their_own_message(tmp_path):
    store = RunStore(tmp_path, disk=FaultyDisk(errno.EROFS))
    store.save_state("0001-api", np.full((16, 2), np.nan))
    assert store.health.state == "read_only" and "read-only" in store.health.detail
    store = RunStore(tmp_path, disk=FaultyDisk(errno.EIO))
    store.save_jpeg("0001-api", "detections", b"x")
    assert store.health.state == "failed" and str(tmp_path) not in store.health.detail


def test_the_event_hub_never_raises_to_its_producer():
    def broken_log(event):
        raise OSError(errno.ENOSPC, "No space left on device")

    hub = EventHub(log=broken_log)
    event = hub.publish("link", state="up", odd=object())
    assert event["type"] == "link" and hub.history("link")


def test_plan_files_keep_what_replays_the_plan(tmp_path):
    plan = {"shot": {"angle": 1.0}, "balls": [[0.5, 0.5]] + [None] * 15, "group": "open",
            "paths": [[[0.1, 0.2]] * 500] * 16, "sweep": {"angles": list(range(360))},
            "alternatives": [{"shot": {"angle": 2.0}, "paths": [[0.0]] * 500}]}
    store = RunStore(tmp_path)
    path = store.save_json("0001-api", "plan", plan)
    saved = json.loads(path.read_text())
    assert saved == slim_plan(plan) and "paths" not in saved and "sweep" not in saved
    assert saved["alternatives"] == [{"shot": {"angle": 2.0}}]
    assert saved["balls"] == plan["balls"] and saved["shot"] == plan["shot"]
    assert path.stat().st_size < len(json.dumps(plan)) / 10


def test_retention_deletes_old_runs_then_the_oldest_past_the_size_cap(tmp_path):
    runs = tmp_path / "runs"
    old, older, recent = runs / "20200101-000000-aaaa", runs / "20200102-000000-bbbb", \
        runs / "20200103-000000-cccc"  # fmt: skip
    for run, size in ((old, 10), (older, 600), (recent, 600)):
        run.mkdir(parents=True)
        (run / "0001-api-photo.jpg").write_bytes(b"x" * size)
    forty_days = time.time() - 40 * 86400
    os.utime(old, (forty_days, forty_days))
    store = RunStore(tmp_path, retention=Retention(max_bytes=1000, max_age_days=30))
    store.enforce_retention()
    assert not old.exists(), "older than the age limit"
    assert not older.exists() and recent.exists(), "the oldest goes first past the size cap"
    assert store.root.exists()
    # The run being written, alone over the cap, loses its oldest items, never its event log.
    for n in range(1, 6):
        store.save_photo(f"{n:04d}-api", b"\xff\xd8" + b"x" * 400)
    store.log_event({"type": "kept"})
    recent_size = 600
    store.retention = Retention(max_bytes=1000 + recent_size)
    store.enforce_retention()
    left = sorted(p.name for p in store.root.iterdir())
    assert "events.jsonl" in left and "0005-api-photo.jpg" in left
    assert "0001-api-photo.jpg" not in left


class _SlowFirstRemoval(Disk):
    """The first removal stalls, as a thread the scheduler sets aside does."""

    def __init__(self):
        self.stalled = False

    def remove(self, path):
        if not self.stalled:
            self.stalled = True
            time.sleep(0.3)
        super().remove(path)


def test_retention_passes_never_overlap_and_trim_the_current_run_only_to_the_cap(tmp_path):
    # CI once lost every photo of the run being written: the writes' background passes ran at
    # once over the same listing, each counting only its own deletions. Here the first pass
    # stalls on its first removal while a second one starts.
    store = RunStore(tmp_path, disk=_SlowFirstRemoval(), retention=Retention(max_bytes=10**9))
    for n in range(20):
        store.save_photo(f"{n:04d}-api", b"\xff\xd8" + b"x" * 98)  # 100 bytes each
    cap = 1000
    store.retention = Retention(max_bytes=cap)
    first = threading.Thread(target=store.enforce_retention)
    first.start()
    time.sleep(0.05)
    store.enforce_retention()
    first.join(timeout=WAIT)
    kept = sum(p.stat().st_size for p in store.root.iterdir() if p.name[:4].isdigit())
    assert 0.9 * cap - 100 <= kept <= 0.9 * cap, f"{kept} bytes kept of a {cap}-byte cap"


def test_the_event_log_is_rotated_past_its_size(tmp_path):
    store = RunStore(tmp_path, retention=Retention(max_log_bytes=2000))
    for n in range(100):
        store.log_event({"type": "noise", "n": n, "pad": "x" * 40})
    total = sum(p.stat().st_size for p in store.root.glob("events*.jsonl"))
    assert (store.root / "events.1.jsonl").exists() and total <= 2 * 2000 + 200


# -- the pipeline, with a vision and a planner that the test controls -----------------------------
class FakeVision:
    """Decodes nothing, finds a fixed table: the pipeline's logic without the computation."""

    def __init__(self):
        self.analyses = threading.BoundedSemaphore(2)

    def decode(self, data):
        if not data.startswith(b"\xff\xd8"):
            from physics.errors import BadInput

            raise BadInput("not an image", hint="send a JPEG", code="bad_image")
        return data

    def detect(self, image):
        balls = np.full((16, 2), np.nan)
        balls[0], balls[1] = (0.5, 0.5), (1.0, 0.5)
        return balls, {"balls": balls.tolist(), "warnings": []}, b"\xff\xd8preview"


class SlowPlanner:
    """A planner that holds each plan until the test releases it."""

    def __init__(self):
        self.lock = threading.Lock()
        self.entered = threading.Event()
        self.release = threading.Event()
        self.params = Params()

    def plan(self, balls, group="open", game=None):
        self.entered.set()
        assert self.release.wait(WAIT), "the test never released the plan"
        return {"shot": {"x": 0.5, "y": 0.5, "angle": 0.0, "power": 2}, "sweep": {},
                "balls": balls.tolist(), "group": group}


@pytest.fixture
def pipeline_parts(tmp_path):
    built = []

    def make(disk=None, request_limit=300.0):
        hub = EventHub()
        store = RunStore(tmp_path, disk=disk)
        hub._log = store.log_event
        camera = CameraHub(hub, Params(), source=lambda: b"\xff\xd8photo")
        sent = []

        def send_shot(x, y, angle, power, on_sent):
            on_sent(1)
            sent.append((x, y, angle, power))
            return 1

        planner = SlowPlanner()
        p = Pipeline(hub, store, camera, FakeVision(), planner, send_shot,
                     request_limit=request_limit)
        p.start()
        built.append(p)
        return p, planner, sent

    yield make
    for p in built:
        p.planner.release.set()
        p.close(timeout=WAIT)


def wait_idle(pipeline):
    deadline = time.monotonic() + WAIT
    while not pipeline.idle:
        assert time.monotonic() < deadline, "the pipeline never became idle"
        time.sleep(0.01)


def test_a_shot_cancelled_while_its_plan_was_slow_is_never_sent(pipeline_parts):
    pipeline, planner, sent = pipeline_parts()
    assert pipeline.shot_request()
    assert planner.entered.wait(WAIT)
    assert pipeline.cancel("cancel was pressed")
    # A press after the cancel starts afresh: it is not joined to the cancelled request.
    assert pipeline.shot_request()
    planner.release.set()
    wait_idle(pipeline)
    assert len(sent) == 1, "the cancelled request sent nothing, the fresh one its shot"
    outcomes = [e["timeline"]["outcome"] for e in pipeline.hub.history("timeline")
                if e["timeline"]["outcome"] != "running"]
    assert outcomes == ["cancelled", "sent"]
    assert not pipeline.busy


def test_the_machines_cancel_event_cancels_the_request_in_hand(pipeline_parts):
    pipeline, planner, sent = pipeline_parts()
    pipeline.shot_request()
    assert planner.entered.wait(WAIT)
    pipeline.hub.publish("robot", event="cancel")
    planner.release.set()
    wait_idle(pipeline)
    assert sent == [] and pipeline.hub.history("request")[-1]["state"] == "not_sent"


def test_a_full_disk_does_not_stop_the_pipeline(pipeline_parts):
    disk = FaultyDisk(errno.ENOSPC)
    pipeline, planner, sent = pipeline_parts(disk=disk)
    planner.release.set()
    pipeline.shot_request()
    wait_idle(pipeline)
    assert len(sent) == 1, "the robot keeps playing"
    assert pipeline.last_plan["warnings"][0].startswith("not stored: data disk full")
    assert no_tmp_left(pipeline.store.root) == []
    disk.error = None
    pipeline.shot_request()
    wait_idle(pipeline)
    assert len(sent) == 2 and pipeline.store.ok and "warnings" not in pipeline.last_plan


def test_a_photo_that_cannot_be_decoded_is_not_kept(pipeline_parts):
    from physics.errors import BadInput

    pipeline, _, _ = pipeline_parts()
    with pytest.raises(BadInput):
        pipeline.detect_photo(b"garbage" * 100, "0001-api")
    assert not list(pipeline.store.root.glob("*-photo*"))


def test_the_watchdog_ends_a_stuck_request_and_says_why(pipeline_parts):
    pipeline, planner, sent = pipeline_parts(request_limit=0.05)
    pipeline.shot_request()
    assert planner.entered.wait(WAIT) and pipeline.busy
    assert pipeline.watchdog(now=time.monotonic() + 1.0) is not None
    assert not pipeline.busy, "busy can never stick"
    assert pipeline.errors[-1]["stage"] == "watchdog"
    planner.release.set()  # the stuck job ends late: it must not send its shot
    wait_idle(pipeline)
    assert sent == []


def test_the_watchdog_restarts_a_dead_worker(pipeline_parts):
    pipeline, planner, sent = pipeline_parts()
    planner.release.set()
    pipeline._jobs.put(None)  # the real worker ends, as if it had died
    pipeline._thread.join(WAIT)
    pipeline._hand = Request(99, "mcu", time.monotonic())  # busy, with nobody to end it
    watchdog = Watchdog(pipeline, pipeline.store)
    watchdog.check()
    assert "restarted" in watchdog.actions[-1]
    assert not pipeline.busy and pipeline._thread.is_alive()
    pipeline.shot_request()
    wait_idle(pipeline)
    assert len(sent) == 1


def test_a_burst_of_new_rack_presses_breaks_two_racks_on_one_thread():
    from app.robot.virtual_robot import VirtualRobot

    robot = VirtualRobot(EventHub(), Params())
    hold, broken = threading.Event(), []

    def break_rack():
        hold.wait(WAIT)
        broken.append(1)

    robot.break_rack = break_rack
    for _ in range(100):
        robot.press("rack")
    racks = [t for t in threading.enumerate() if t.name == "new-rack"]
    assert len(racks) == 1
    hold.set()
    racks[0].join(WAIT)
    assert broken == [1, 1], "the one running and one queued"


def test_a_reconnect_flood_is_refused_past_the_stream_limit():
    import asyncio

    from app.server.events import SUBSCRIBER_LIMIT
    from physics.errors import BadInput

    hub = EventHub()

    async def flood():
        for _ in range(SUBSCRIBER_LIMIT):
            hub.subscribe()
        with pytest.raises(BadInput) as info:
            hub.subscribe()
        assert info.value.code == "too_many_streams"

    asyncio.run(flood())
    assert hub.count("dashboard") == SUBSCRIBER_LIMIT


def test_decodes_are_bounded_and_the_rest_wait(monkeypatch):
    from app import table_input
    from app.server.stages import DECODES, VisionStage

    active, peak, release = [0], [0], threading.Event()
    lock = threading.Lock()

    def held_decode(data, params):
        with lock:
            active[0] += 1
            peak[0] = max(peak[0], active[0])
        release.wait(WAIT)
        with lock:
            active[0] -= 1
        return data

    monkeypatch.setattr(table_input, "decode_photo", held_decode)
    stage = VisionStage(Params())
    burst = [threading.Thread(target=stage.decode, args=(b"x",)) for _ in range(3 * DECODES)]
    for t in burst:
        t.start()
    deadline = time.monotonic() + WAIT
    while active[0] < DECODES:
        assert time.monotonic() < deadline, "no decode started"
        time.sleep(0.01)
    time.sleep(0.2)  # room for a decode past the bound to start, if the bound did not hold
    assert peak[0] == DECODES and sum(t.is_alive() for t in burst) == 3 * DECODES
    release.set()
    for t in burst:
        t.join(WAIT)
    assert peak[0] == DECODES and active[0] == 0


def test_a_server_that_is_stopping_refuses_plans_with_503_and_retry_after(client_factory):
    client, services = client_factory()
    services.admission.close()
    r = client.post("/api/plan", json={"balls": [[0.5, 0.46], [1.2, 0.5]] + [None] * 14})
    assert r.status_code == 503 and r.json()["error"] == "unavailable" and r.json()["hint"]
    assert int(r.headers["retry-after"]) >= 1
