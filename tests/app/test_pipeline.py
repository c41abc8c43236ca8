"""The shot pipeline on the virtual robot (firmware over a pty, synthetic camera, vision, planner):
the whole hop chain, camera silence, cancel during planning, no shot found, one request at a
time, an unsolicited photo, and everything kept on disk."""

from __future__ import annotations

import json
import time

import numpy as np

from physics import table_state

PIPELINE_WAIT = 240.0  # s for one request end to end (first plan of a process compiles)
PLAY_WAIT = 60.0  # s for the machine to move, strike, and the table to be simulated
CUE_ONLY = [0.5, 0.46]


def final_timeline(recorder, timeout=PIPELINE_WAIT):
    event = recorder.wait_for("timeline", timeout,
                              lambda e: e["timeline"]["outcome"] != "running")
    assert event is not None, recorder.kinds()[-30:]
    return event["timeline"]


def stages(timeline):
    return {s["name"]: s for s in timeline["stages"]}


def start(services_factory, recorder, **kw):
    services = services_factory(**kw)
    services.hub.listen(recorder.hub_listener)
    return services


def sparse_table(robot):
    """Put a few well separated balls on the virtual table (fast to plan, easy to see)."""
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1], balls[9], balls[8] = CUE_ONLY, (1.2, 0.5), (1.4, 0.25), (1.0, 0.72)
    robot.set_table(balls)
    return balls


def test_take_shot_goes_through_every_hop_and_is_kept(services_factory, recorder):
    services = start(services_factory, recorder)
    truth = sparse_table(services.robot)
    services.robot.press("shot")
    tl = final_timeline(recorder)
    assert tl["outcome"] == "sent", tl
    st = stages(tl)
    for name in ("request", "photo", "vision", "plan", "sent", "receipt"):
        assert st[name]["state"] == "done", (name, st[name])
        assert st[name]["duration"] is not None
    # The machine executed it and the table moved on.
    assert recorder.wait_for("robot", PLAY_WAIT, lambda e: e["event"] == "shot_executed")
    assert recorder.wait_for("table", PLAY_WAIT)
    # Everything is on disk: photo, detection, the table-state file, the plan.
    root = services.store.root
    item = tl["run"]
    state = table_state.read(root / f"{item}-state.txt")
    assert np.array_equal(np.isnan(state[:, 0]), np.isnan(truth[:, 0]))
    plan = json.loads((root / f"{item}-plan.json").read_text())
    assert plan["shot"] == services.pipeline.last_plan["shot"]
    assert (root / f"{item}-photo.jpg").stat().st_size > 0
    assert (root / f"{item}-detections.jpg").stat().st_size > 0
    logged = [json.loads(line)["type"] for line in (root / "events.jsonl").open()]
    assert {"timeline", "plan", "photo", "mcu", "robot"} <= set(logged)
    # The chart of score over angle comes with the plan: its sweep, per power.
    assert len(plan["sweep"]["scores"]) == 3 and plan["sweep"]["angle_step_deg"] > 0


def test_silent_camera_is_asked_five_times_then_the_user_is_told(services_factory, recorder):
    services = start(services_factory, recorder, camera="phone")  # no camera page open
    services.robot.press("shot")
    assert recorder.wait_for("capture", PIPELINE_WAIT)
    # A second request while one is in hand joins it (the µC would be answered once).
    assert services.pipeline.shot_request() is False
    tl = final_timeline(recorder)
    assert tl["outcome"] == "error"
    assert stages(tl)["photo"]["state"] == "error"
    attempts = services.params.serial.attempts
    assert len(recorder.of("capture")) == attempts
    error = recorder.wait_for("error", 1)
    assert error["stage"] == "photo" and "camera" in error["hint"]
    assert services.bridge.shots_sent == 0
    assert recorder.of("request")[0]["state"] == "joined"


def test_cancel_during_planning_the_plan_is_sent_and_ignored(services_factory, recorder):
    services = start(services_factory, recorder)
    sparse_table(services.robot)
    planning = []

    def cancel_when_planning(event):
        if event["type"] == "timeline" and not planning:
            if stages(event["timeline"])["plan"]["state"] == "running":
                planning.append(True)
                services.robot.press("cancel")

    services.hub.listen(cancel_when_planning)
    services.robot.press("shot")
    tl = final_timeline(recorder)
    assert planning, "the plan stage never ran"
    assert tl["outcome"] == "sent"  # the PC finishes and sends (seed §2.5) ...
    ignored = recorder.wait_for("robot", PLAY_WAIT, lambda e: e["event"] == "shot_ignored")
    assert ignored is not None and ignored["reason"] == "cancelled"  # ... the µC ignores it
    assert not [e for e in recorder.of("robot") if e["event"] == "shot_executed"]


def test_no_shot_found_sends_nothing_and_tells_the_user(services_factory, recorder):
    services = start(services_factory, recorder)
    balls = np.full((16, 2), np.nan)
    balls[0] = CUE_ONLY  # nothing to play
    services.robot.set_table(balls)
    services.robot.press("shot")
    tl = final_timeline(recorder)
    assert tl["outcome"] == "no_shot"
    error = recorder.wait_for("error", 1, lambda e: e["error"] == "no_shot")
    assert error is not None and "cancel" in error["hint"]
    assert services.bridge.shots_sent == 0


def test_unsolicited_photo_is_planned_for_the_dashboard(services_factory, recorder):
    services = start(services_factory, recorder, camera="phone")
    sparse_table(services.robot)
    photo = services.robot.photo()
    assert services.pipeline.frame(photo) == "plan"
    tl = final_timeline(recorder)
    assert tl["source"] == "frame" and tl["outcome"] == "planned", tl
    assert recorder.wait_for("plan", 1) is not None
    assert services.bridge.shots_sent == 0


def test_a_bug_in_a_stage_ends_the_run_as_an_error_the_user_sees(services_factory, recorder,
                                                                 monkeypatch):
    services = start(services_factory, recorder)
    sparse_table(services.robot)

    def broken(image):
        raise RuntimeError("detector exploded")

    monkeypatch.setattr(services.vision, "detect", broken)
    services.robot.press("shot")
    tl = final_timeline(recorder, timeout=60)  # not left "running" forever
    assert tl["outcome"] == "error"
    assert stages(tl)["vision"]["state"] == "error"
    error = recorder.wait_for("error", 1, lambda e: e["error"] == "internal")
    assert error is not None and "detector exploded" in error["detail"] and error["hint"]
    assert error["stage"] == "vision" and error["run"] == tl["run"]
    assert services.bridge.shots_sent == 0
    deadline = time.monotonic() + 5
    while services.pipeline.busy and time.monotonic() < deadline:  # the next one is served
        time.sleep(0.01)
    assert not services.pipeline.busy
