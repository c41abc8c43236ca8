"""``app.shot_paths``: only the balls that move, each until it stops or drops, in the plan's
form; the virtual robot's table event carries the paths and first contact of the real stroke."""

from __future__ import annotations

import numpy as np

from app.shot_paths import moving_paths


def test_moving_paths_keeps_the_moving_balls_until_rest():
    T, dt = 50, 0.01
    path = np.full((T, 16, 2), np.nan)
    path[:, 0] = np.linspace([0.5, 0.5], [1.0, 0.5], T)  # the cue ball rolls
    path[:, 1] = [1.2, 0.3]  # ball 1 stays put
    path[:30, 2] = np.linspace([1.5, 0.2], [1.8, 0.0], 30)  # ball 2 drops after 30 samples
    out = moving_paths(path, rest_time=0.40, dt=dt)
    assert out["dt"] == dt
    assert set(out["balls"]) == {"0", "2"}
    assert len(out["balls"]["0"]) == 41  # samples 0 … rest_time / dt
    assert len(out["balls"]["2"]) == 30
    assert out["balls"]["0"][0] == [0.5, 0.5]


def test_the_virtual_robots_table_event_carries_the_real_paths(services_factory):
    services = services_factory()
    robot = services.robot
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1] = (0.5, 0.46), (1.0, 0.46)
    robot.set_table(balls)
    events = []
    services.hub.listen(lambda e: events.append(e) if e["type"] == "table" else None)
    robot._play(0.0, 1.5, "shot")  # straight at ball 1
    event = events[-1]
    assert event["first_contact"] == 1
    assert event["before"][1] == [1.0, 0.46]
    moved = event["paths"]["balls"]
    assert {"0", "1"} <= set(moved)
    assert np.allclose(moved["0"][0], (0.5, 0.46), atol=0.02)  # from the cue ball (with noise)
