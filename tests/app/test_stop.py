"""The emergency stop (issue 15): ``POST /api/robot/stop`` cancels the request in hand and sends
the protocol-v2 stop frame over the serial link; the firmware ends a motion before its next step
and ignores a late shot; a seed board that never receipts it is reported; and the stop is acted
on while plans are queued (behaviour and order, never timing)."""

from __future__ import annotations

import threading
import time

import numpy as np

from app.robot.bridge import MicroBridge
from app.server.events import EventHub
from firmware import protocol

WAIT = 30.0  # s: liveness bound for threads on a loaded machine (never a timing target)
SPARSE = [[0.5, 0.46], [1.2, 0.5]] + [None] * 14
LOCAL = "127.0.0.1:8000"


def wait_until(done, what: str, timeout: float = WAIT) -> None:
    end = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < end, what
        time.sleep(0.01)


def test_a_stop_over_the_link_ends_a_motion_before_it_reaches_its_park(firmware_link, test_params):
    link, robot, events = firmware_link()
    hub = EventHub()
    bridge = MicroBridge(link.paths[1], hub, test_params)
    bridge.start()
    try:
        wait_until(lambda: bridge.status()["protocol"] == 2 or robot.controller.comm.link.heard,
                   "the hellos were not exchanged")
        robot.press("move")
        assert events.wait_for("state", WAIT, lambda d: d["state"] == "moving"), "no move"
        answer = bridge.stop()
        assert answer["sent"] and answer["protocol"] == 2
        assert events.wait_for("stop", WAIT), "the firmware never got the stop"
        assert events.wait_for("state", WAIT, lambda d: d["state"] == "cooldown")
        wait_until(lambda: bridge.stop_state == "receipted", "the stop was not receipted")
        states = [d for d in events.of("state")]
        moving = next(i for i, d in enumerate(states) if d["state"] == "moving")
        after = states[moving + 1]
        assert after["state"] == "cooldown" and after.get("reason") == "cancel", states
        assert robot.controller.mode in ("cooldown", "idle")
        assert not any(d.get("reason") == "parked" for d in states[moving:]), "it reached park"
    finally:
        bridge.close()


def test_a_stop_while_a_shot_is_awaited_makes_the_late_shot_ignored(firmware_link, test_params):
    link, robot, events = firmware_link()
    hub = EventHub()
    requested = threading.Event()
    patient = test_params.with_values({"serial": {"receipt_timeout": 1.0}})  # a loaded machine
    bridge = MicroBridge(link.paths[1], hub, patient, on_request=requested.set)
    bridge.start()
    try:
        robot.press("shot")
        assert requested.wait(WAIT), "no shot request"
        assert events.wait_for("state", WAIT, lambda d: d["state"] == "awaiting_shot")
        bridge.stop()
        assert events.wait_for("state", WAIT, lambda d: d["state"] == "cooldown")
        bridge.send_shot(0.5, 0.5, 1.0, 1)  # the PC's late shot: receipted, never struck
        assert events.wait_for("shot_ignored", WAIT, lambda d: d["reason"] == "cancelled")
        assert events.of("shot_executed") == []
    finally:
        bridge.close()


class SilentPort:
    """A board that reads nothing: the seed firmware treats a stop frame as garbage."""

    def __init__(self):
        self.written: list[bytes] = []
        self.in_waiting = 0

    def read(self, n=1):
        time.sleep(0.01)
        return b""

    def write(self, data):
        self.written.append(bytes(data))
        return len(data)

    def flush(self):
        pass

    def close(self):
        pass


def test_a_seed_board_never_receipts_the_stop_and_the_bridge_says_so(test_params):
    port = SilentPort()
    hub = EventHub()
    events: list[dict] = []
    hub.listen(events.append)
    bridge = MicroBridge("fake://seed", hub, test_params, opener=lambda *a, **k: port)
    bridge.start()
    try:
        assert bridge.stop()["sent"]
        wait_until(lambda: bridge.stop_state == "unconfirmed", "the bridge never gave up")
        stops = [w for w in port.written if w[0] == protocol.V2_START and w[3] ==
                 protocol.TYPE_STOP]
        assert len(stops) == test_params.serial.attempts
        assert len(set(stops)) == 1, "a resend keeps its sequence number"
        assert all(protocol.clean_for_v1(w) for w in stops), "a seed board could misread it"
        assert protocol.Parser(protocol.FROM_PC).feed(stops[0]) == []  # garbage to v1
        assert any(e["type"] == "link" and "did not receipt the stop" in e["detail"]
                   for e in events)
        assert bridge.status()["stop"] == "unconfirmed"
    finally:
        bridge.close()


def test_a_seed_only_server_says_the_link_has_no_stop(test_params):
    bridge = MicroBridge("fake://x", EventHub(), test_params, protocol_version=1)
    answer = bridge.stop()
    assert not answer["sent"] and answer["protocol"] == 1 and "stop button" in answer["detail"]


def test_the_stop_route_is_acted_on_while_plans_are_queued(client_factory):
    client, services = client_factory(plan_queue=4)
    release, entered = threading.Event(), threading.Semaphore(0)

    def slow_plan(balls, group="open", game=None):
        entered.release()
        release.wait(WAIT)
        return {"shot": {"x": 0.4, "y": 0.4, "angle": 1.0, "power": 1}, "sweep": {},
                "balls": np.asarray(balls).tolist(), "score": 1.0}

    services.planner.plan = slow_plan
    events: list[dict] = []
    services.hub.listen(events.append)
    answers = []

    def post_plan():
        answers.append(client.post("/api/plan", json={"balls": SPARSE}).status_code)

    planners = [threading.Thread(target=post_plan) for _ in range(3)]
    for t in planners:
        t.start()
    assert entered.acquire(timeout=WAIT), "no plan started"
    wait_until(lambda: services.admission.in_hand >= 3, "the plans were not in hand")
    # A shot request from the machine: its plan queues behind the planner too.
    assert client.post("/api/robot/shot").status_code == 200
    wait_until(lambda: services.pipeline.busy and services.pipeline._current == "mcu",
               "the shot request did not reach the pipeline")

    r = client.post("/api/robot/stop")
    assert r.status_code == 200, r.text
    body = r.json()
    answered_at = len(events)
    assert body["stopped"] and body["cancelled"] and body["link"]["sent"], body
    assert answers == [], "the stop waited for a plan"
    assert services.admission.in_hand >= 3
    robot_events = lambda: [e for e in events if e["type"] == "robot"]  # noqa: E731
    wait_until(lambda: any(e["event"] == "stop" for e in robot_events()),
               "the firmware never got the stop")
    wait_until(lambda: services.robot.state == "cooldown" or any(
        e["event"] == "state" and e["state"] == "cooldown" for e in robot_events()),
        "the machine did not stop")

    release.set()
    for t in planners:
        t.join(WAIT)
    assert sorted(answers) == [200, 200, 200]
    wait_until(lambda: services.pipeline.idle, "the pipeline did not end the request")
    after = events[answered_at:]
    assert not any(e["type"] == "mcu" and e.get("message") == "shot" for e in after), \
        "a shot was sent after the stop was answered"
    assert not any(e["type"] == "robot" and e["event"] == "shot_executed" for e in events)
    assert any(e["type"] == "request" and e.get("state") == "not_sent" for e in after)


def test_a_web_page_cannot_stop_or_drive_the_robot_and_the_stop_is_documented(client_factory):
    client, services = client_factory()
    sent = []
    services.bridge.stop = lambda: sent.append(1) or {"sent": True}
    r = client.post("/api/robot/stop",
                    headers={"host": LOCAL, "origin": "http://evil.example"})
    assert r.status_code == 403 and sent == []
    paths = client.get("/openapi.json").json()["paths"]
    assert "/api/robot/stop" in paths and "post" in paths["/api/robot/stop"]


def test_off_loopback_the_stop_and_the_buttons_need_the_token(client_factory):
    client, services = client_factory(host="0.0.0.0", camera="phone")
    sent, pressed = [], []
    services.bridge.stop = lambda: sent.append(1) or {"sent": True, "detail": "sent"}
    services.robot.press = pressed.append
    for button in ("stop", "cancel", "move", "shot", "rack"):
        r = client.post(f"/api/robot/{button}")
        assert r.status_code == 401 and r.json()["error"] == "unauthorized", button
    assert sent == [] and pressed == []
    auth = {"authorization": f"Bearer {services.settings.token}"}
    assert client.post("/api/robot/stop", headers=auth).status_code == 200
    wait_until(lambda: sent == [1], "the stop never went to the link")
