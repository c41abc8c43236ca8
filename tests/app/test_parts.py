"""The server's small parts on their own: settings, run storage, the event hub, the timeline,
the rack, the camera hub's attempts."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import numpy as np
import pytest

from app.robot.camera import CameraHub
from app.robot.retry import LinkTimeout
from app.server.events import EventHub, sse_format
from app.server.settings import is_loopback, make_settings
from app.server.storage import RunStore
from app.server.timeline import STAGES, Timeline
from physics import table_state
from physics.errors import BadInput
from physics.layouts import rack
from physics.params import Params


def test_token_only_off_loopback(tmp_path):
    assert make_settings(data_dir=tmp_path).token is None
    assert make_settings(host="localhost", data_dir=tmp_path).token is None
    lan = make_settings(host="0.0.0.0", data_dir=tmp_path)
    assert lan.token and len(lan.token) >= 12
    assert make_settings(host="0.0.0.0", token="given", data_dir=tmp_path).token == "given"
    assert is_loopback("::1") and not is_loopback("192.168.1.5")


@pytest.mark.parametrize("kw", [
    {"port": 70000},
    {"camera": "webcam"},
    {"serial": "/dev/ttyUSB0", "camera": "virtual"},
    {"robot_time_scale": 0.0},
])
def test_bad_settings_are_bad_input(tmp_path, kw):
    with pytest.raises(BadInput) as info:
        make_settings(data_dir=tmp_path, **kw)
    assert info.value.hint


def test_real_board_defaults_to_the_phone_camera(tmp_path):
    s = make_settings(serial="socket://robot.local:7777", data_dir=tmp_path)
    assert s.camera == "phone" and not s.virtual


def test_run_store_keeps_every_item_in_its_own_run_folder(tmp_path):
    a, b = RunStore(tmp_path), RunStore(tmp_path)
    assert a.root != b.root and a.root.parent == b.root.parent == tmp_path / "runs"
    item = a.next_item("mcu")
    assert item == "0001-mcu" and a.next_item("api") == "0002-api"
    balls = rack(Params())
    a.save_state(item, balls)
    assert np.allclose(table_state.read(a.root / f"{item}-state.txt"), balls, atol=1e-6)
    a.save_json(item, "plan", {"score": float("nan"), "v": np.float32(1.5)})
    assert json.loads((a.root / f"{item}-plan.json").read_text()) == {"score": None, "v": 1.5}
    assert a.save_photo(item, b"\xff\xd8jpeg").name == f"{item}-photo.jpg"
    assert a.save_photo(item, b"\x89PNG...").name == f"{item}-photo.png"
    a.log_event({"type": "x", "value": float("inf")})
    a.close()
    assert json.loads((a.root / "events.jsonl").read_text().splitlines()[0])["value"] is None
    assert a.path("../x") is None and a.path(".hidden") is None and a.path("nope.jpg") is None
    assert a.path(f"{item}-photo.jpg") is not None


def test_event_hub_delivers_thread_events_to_async_subscribers():
    hub = EventHub()
    got = []

    async def consume():
        sub = hub.subscribe("camera")
        assert hub.count("camera") == 1
        threading.Thread(target=lambda: [hub.publish("tick", n=i) for i in range(3)]).start()
        for _ in range(3):
            got.append(await asyncio.wait_for(sub.queue.get(), 5))
        hub.close()
        assert await asyncio.wait_for(sub.queue.get(), 5) is None  # the stream's end
        assert hub.count("camera") == 0

    asyncio.run(consume())
    assert [e["n"] for e in got] == [0, 1, 2]
    assert [e["id"] for e in got] == sorted(e["id"] for e in got)
    frame = sse_format(got[0])
    assert frame.startswith("id: ") and frame.endswith("\n\n")
    assert json.loads(frame.split("data: ", 1)[1])["type"] == "tick"


def test_an_event_is_formatted_once_for_every_browser(monkeypatch):
    import app.server.events as events

    hub = EventHub()
    calls = []
    real = events.json.dumps
    monkeypatch.setattr(events.json, "dumps", lambda *a, **k: calls.append(1) or real(*a, **k))
    frames = []

    async def two_browsers():
        subs = [hub.subscribe(), hub.subscribe()]
        hub.publish("plan", shot={"angle": 1.0}, paths=[[0.1, 0.2]] * 50)
        for sub in subs:
            frames.append(sse_format(await asyncio.wait_for(sub.queue.get(), 5)))

    asyncio.run(two_browsers())
    assert frames[0] == frames[1] and len(calls) == 1
    assert json.loads(frames[0].split("data: ", 1)[1])["shot"] == {"angle": 1.0}


def test_event_hub_survives_a_broken_listener():
    hub = EventHub()
    hub.listen(lambda e: 1 / 0)
    assert hub.publish("x", value=float("nan"))["value"] is None
    assert hub.history("x")


def test_timeline_times_stages_and_skips_the_rest():
    tl = Timeline("0001-mcu", "mcu")
    tl.finish("request", attempts=1)
    tl.begin("photo")
    time.sleep(0.01)
    tl.finish("photo", attempts=2)
    tl.skip(*STAGES)
    out = tl.to_json()
    by = {s["name"]: s for s in out["stages"]}
    assert by["photo"]["duration"] >= 0.01 and by["photo"]["attempts"] == 2
    assert by["plan"]["state"] == "skipped" and by["request"]["state"] == "done"


def test_rack_is_a_valid_table_with_the_eight_in_the_middle():
    params = Params()
    balls = table_state.validate(rack(params, np.random.default_rng(3)), params)
    assert not np.isnan(balls).any()
    apex = balls[1:][np.argmin(balls[1:, 0])]
    assert np.isclose(apex[0], 3 * params.table.length / 4)
    row3 = balls[np.isclose(balls[:, 0], balls[8, 0])]
    assert len(row3) == 3 and np.isclose(balls[8, 1], params.table.width / 2)


def test_camera_hub_asks_again_then_gives_up():
    params = Params().with_values({"serial": {"photo_timeout": 0.05, "attempts": 3}})
    hub = EventHub()
    camera = CameraHub(hub, params)
    with pytest.raises(LinkTimeout) as info:
        camera.request_frame()
    assert info.value.link == "camera" and info.value.hint
    assert len(hub.history("capture")) == 3
    # A frame answering the second request is taken.
    answered = []

    def answer_second(event):
        if event["type"] == "capture" and event["attempt"] == 2:
            answered.append(camera.submit_frame(b"photo"))

    hub.listen(answer_second)
    frame, attempts = camera.request_frame()
    assert (frame, attempts) == (b"photo", 2) and answered == [True]
    assert camera.submit_frame(b"late") is False  # nobody waiting: unsolicited


def test_pipeline_close_waits_for_the_running_job_and_drops_the_waiting(tmp_path):
    """A plan cannot be interrupted, so close() lets it end (the interpreter must not exit in
    the middle of a JAX computation) and drops what waits behind it."""
    from app.server.pipeline import Pipeline

    hub = EventHub()
    store = RunStore(tmp_path)
    pipeline = Pipeline(hub, store, CameraHub(hub, Params()), vision=None, planner=None)
    started, ran = threading.Event(), []

    def slow_frame(data):
        started.set()
        time.sleep(0.3)
        ran.append(data)

    pipeline._run_frame = slow_frame
    pipeline.start()
    assert pipeline.frame(b"first") == "plan"
    assert started.wait(5)
    pipeline.close()
    assert ran == [b"first"]
    assert not pipeline.busy
    assert not pipeline._thread.is_alive()
    store.close()
