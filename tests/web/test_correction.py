"""The correction view in headless Chromium against the real server and virtual robot: the
detected balls are drawn over the photo; a ball removed and a ball dragged there change the
table state the next plan is made from, and the correction is saved with the run; with
confirm-before-shot on, a take-shot's plan is not sent until "confirm shot" is pressed."""

from __future__ import annotations

import json
import urllib.request

import numpy as np

from tests.web.test_dashboard import PIPELINE_WAIT_MS, open_dashboard

DRAG_TOLERANCE = 0.03  # m: a ball dropped on the photo lands this near the drop point's table xy


def table_of_four(robot):
    balls = np.full((16, 2), np.nan)
    balls[0], balls[3], balls[11], balls[8] = (0.5, 0.46), (1.2, 0.5), (1.4, 0.25), (1.0, 0.72)
    robot.set_table(balls)
    return balls


def upload(base, data: bytes) -> dict:
    req = urllib.request.Request(base + "/api/camera/frame", data=data, method="POST",
                                 headers={"Content-Type": "image/jpeg"})
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())


def test_a_misread_corrected_on_the_photo_is_what_is_planned(live_server, browser_factory,
                                                              diagnosis, screenshot):
    base, services = live_server()
    table_of_four(services.robot)
    page, errors = open_dashboard(browser_factory(), base, {"width": 1400, "height": 900})
    assert upload(base, services.robot.photo())["used_for"] == "plan"
    page.wait_for_selector("#photo-overlay g.oball[data-ball='11']", timeout=PIPELINE_WAIT_MS)
    assert page.locator("#photo-overlay g.oball").count() == 4, diagnosis(services)
    detection = services.pipeline.last_detection
    run = detection["run"]
    page.wait_for_function("document.querySelector('#alternatives li:not(.muted)') !== null",
                           timeout=PIPELINE_WAIT_MS)

    # remove ball 11: click it, then "remove"
    page.click("#photo-overlay g.oball[data-ball='11'] circle")
    assert page.locator("#corr-selected").is_visible()
    page.click("#corr-remove")
    assert page.locator("#photo-overlay g.oball[data-ball='11']").count() == 0
    # drag ball 3 to the middle of the photo
    box = page.locator("#photo-overlay g.oball[data-ball='3'] circle").bounding_box()
    svg = page.locator("#photo-overlay").bounding_box()
    start = (box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    drop = (svg["x"] + 0.55 * svg["width"], svg["y"] + 0.5 * svg["height"])
    page.mouse.move(*start)
    page.mouse.down()
    page.mouse.move(start[0] + 5, start[1] + 5, steps=2)
    page.mouse.move(*drop, steps=8)
    page.mouse.up()
    page.locator("#photo").scroll_into_view_if_needed()
    screenshot(page, "correction-view")
    page.click("#corr-apply")
    page.wait_for_function(
        "document.getElementById('corr-status').textContent.includes('correction saved')",
        timeout=PIPELINE_WAIT_MS)

    plan = services.pipeline.last_plan
    assert plan["balls"][11] is None, "the plan still has the removed ball"
    # the drop point, mapped through the photo's own pixel → table homography
    u = detection["image"][0] * 0.55
    v = detection["image"][1] * 0.5
    H = np.array(detection["to_table"])
    p = H @ [u, v, 1.0]
    expected = p[:2] / p[2]
    assert np.linalg.norm(np.array(plan["balls"][3]) - expected) < DRAG_TOLERANCE, (
        plan["balls"][3], expected)
    record = json.loads(services.store.path(f"{run}-correction.json").read_text())
    assert "ball 11 removed" in record["changes"]
    assert any(c.startswith("ball 3 moved") for c in record["changes"])
    assert services.store.path(f"{run}-corrected-state.txt") is not None
    assert errors == []


def test_confirm_before_shot_holds_the_shot_until_confirmed(live_server, browser_factory,
                                                            diagnosis, screenshot):
    base, services = live_server()
    table_of_four(services.robot)
    page, errors = open_dashboard(browser_factory(), base, {"width": 1400, "height": 900})
    assert not page.locator("#corr-setting").is_checked(), "the virtual robot's default is off"
    page.click("#corr-setting")
    # the click flips the box at once; the server's answer marks it saved
    page.wait_for_selector("#corr-setting[data-saved='true']", state="attached",
                           timeout=PIPELINE_WAIT_MS)
    assert services.confirmation.enabled
    page.click("#btn-shot")
    page.wait_for_selector("#corr-confirm:not([hidden])", timeout=PIPELINE_WAIT_MS)
    # the plan is made and drawn over the photo, but nothing was sent to the machine
    page.wait_for_selector("#photo-overlay g.oball[data-ball='0']", timeout=PIPELINE_WAIT_MS)
    sent = [e for e in services.hub.history()
            if e.get("type") == "robot" and e.get("event") == "shot_executed"]
    assert sent == [], "a shot was struck before it was confirmed"
    assert services.confirmation.pending is not None, diagnosis(services)
    assert "waits for your confirmation" in page.locator("#corr-status").inner_text()
    page.locator("#corr-confirm").scroll_into_view_if_needed()
    screenshot(page, "confirm-before-shot")
    page.click("#corr-confirm")
    try:
        head = page.wait_for_selector(".timeline-head:not(.outcome-running)",
                                      timeout=PIPELINE_WAIT_MS)
    except Exception as exc:
        raise AssertionError(f"no outcome; server: {diagnosis(services)}") from exc
    assert "outcome-sent" in head.get_attribute("class"), diagnosis(services)
    assert errors == []


def test_corrections_are_checked(services_factory):
    from fastapi.testclient import TestClient

    from app.server.app import create_app

    services = services_factory()
    with TestClient(create_app(services=services)) as client:
        unknown = client.post("/api/table/correct", json={"run": "0009-frame",
                                                          "balls": [None] * 16})
        assert unknown.status_code == 404, unknown.text
        services.store.save_json("0001-frame", "detection", {"balls": [None] * 16})
        no_cue = [None] * 16
        no_cue[3] = [1.0, 0.5]
        bad = client.post("/api/table/correct", json={"run": "0001-frame", "balls": no_cue})
        assert bad.status_code == 422 and "cue" in bad.json()["detail"], bad.text
        short = client.post("/api/table/correct", json={"run": "0001-frame", "balls": [None]})
        assert short.status_code == 422
        nothing = client.post("/api/table/confirm", json={})
        assert nothing.status_code == 409 and nothing.json()["error"] == "nothing_to_confirm"
        assert client.get("/api/table/confirmation").json()["confirm_before_shot"] is False
        on = client.post("/api/table/confirmation", json={"confirm_before_shot": True})
        assert on.json()["confirm_before_shot"] is True and services.confirmation.enabled


class _Hub:
    def __init__(self):
        self.events = []

    def publish(self, kind, **data):
        self.events.append((kind, data))


class _Store:
    def __init__(self):
        self.saved = {}

    def save_json(self, item, name, obj):
        self.saved[(item, name)] = obj
        return item

    def save_state(self, item, balls):
        self.saved[(item, "state")] = balls
        return item


def test_the_gate_sends_only_what_was_confirmed():
    import threading

    from app.server.confirmation import Confirmation
    from physics.params import Params

    hub, store = _Hub(), _Store()
    gate = Confirmation(hub, store, Params(), enabled=True, wait=0.5)
    balls = np.full((16, 2), np.nan)
    balls[0], balls[5] = (0.5, 0.46), (1.2, 0.5)
    plan = {"shot": {"angle": 0.1}}
    never = lambda: False  # noqa: E731
    # not confirmed in time: nothing to send
    assert gate.before_shot("0001-mcu", balls, plan, never, lambda b: plan) is None
    assert hub.events[-1][1]["state"] == "expired"
    # confirmed: the plan as it was
    gate.wait = 30.0
    threading.Timer(0.3, lambda: gate.confirm("0002-mcu")).start()
    assert gate.before_shot("0002-mcu", balls, plan, never, lambda b: plan) is plan
    # corrected while waiting: planned again from the corrected state, which waits again
    replanned = []
    fixed = [None if np.isnan(b[0]) else list(b) for b in balls]
    fixed[5] = None

    def replan(b):
        replanned.append(b)
        threading.Timer(0.3, lambda: gate.confirm(None)).start()
        return {"shot": {"angle": 0.2}}

    threading.Timer(0.3, lambda: gate.correct("0003-mcu", fixed, balls, replan)).start()
    out = gate.before_shot("0003-mcu", balls, plan, never, replan)
    assert out == {"shot": {"angle": 0.2}} and np.isnan(replanned[0][5, 0])
    assert store.saved[("0003-mcu", "correction")]["changes"] == ["ball 5 removed"]
    # cancelled while waiting
    assert gate.before_shot("0004-mcu", balls, plan, lambda: True, replan) is None
    # off: the plan at once
    gate.enabled = False
    assert gate.before_shot("0005-mcu", balls, plan, never, replan) is plan
