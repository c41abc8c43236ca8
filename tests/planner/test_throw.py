"""Throw-corrected ghost-ball aims (physics.throw): the corrected direction sends the object
ball where it was meant to go in the simulator, the plain ghost ball does not."""

import math

import numpy as np
import pytest

from physics import planner, simulate, throw
from physics.params import Params

REALISTIC = Params().with_values({"physics": {"model": "realistic"}})
SEED = Params().with_values({"physics": {"model": "seed"}})
R = REALISTIC.ball.radius
ON_LINE_DEG = 0.05  # the corrected shot's object ball leaves the aim line by less than this
PLAIN_MISS_DEG = 1.0  # ... where the plain ghost ball's misses by more than this


def table():
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1] = (0.5, 0.5), (1.0, 0.6)
    return balls


def heading_error_deg(balls, angle, speed, target, params) -> float:
    """Angle between the object ball's line to where it stopped and its line to ``target``."""
    out = simulate(balls, np.array([angle]), np.array([speed]), params)
    d, want = out.final[0, 1] - balls[1], np.asarray(target) - balls[1]
    return math.degrees(math.atan2(d[0] * want[1] - d[1] * want[0], d @ want))


def plain_ghost(balls, target) -> float:
    u = (np.asarray(target) - balls[1]) / np.linalg.norm(np.asarray(target) - balls[1])
    g = balls[1] - 2 * R * u - balls[0]
    return math.atan2(g[1], g[0])


@pytest.mark.parametrize("target", [(1.3, 0.9), (1.35, 0.45)])
def test_the_corrected_aim_takes_out_the_throw_of_a_soft_cut(target):
    balls, speed = table(), 0.6  # soft: the object ball stops on the cloth, before any cushion
    angle = throw.corrected_ghost_angles(balls[0], balls[1][None], np.array([target]),
                                         np.array([speed]), REALISTIC)[0, 0]  # fmt: skip
    plain = plain_ghost(balls, target)
    assert abs(heading_error_deg(balls, plain, speed, target, REALISTIC)) > PLAIN_MISS_DEG
    assert abs(heading_error_deg(balls, angle, speed, target, REALISTIC)) < ON_LINE_DEG


def test_without_ball_friction_the_corrected_aim_is_the_ghost_ball():
    balls, target = table(), (1.3, 0.9)
    angles = throw.corrected_ghost_angles(balls[0], balls[1][None], np.array([target]),
                                          np.array([0.6, 2.5]), SEED)[:, 0]  # fmt: skip
    assert np.allclose(angles, plain_ghost(balls, target) % (2 * math.pi), atol=1e-9)


def test_a_cut_of_90_degrees_or_a_cue_ball_that_stops_short_has_no_aim():
    balls = table()
    behind = balls[1] + (balls[1] - balls[0])  # the object ball would go back at the cue ball
    back = 2 * balls[1] - behind
    angles = throw.corrected_ghost_angles(balls[0], balls[1][None], back[None],
                                          np.array([2.5]), REALISTIC)  # fmt: skip
    assert np.isnan(angles).all()
    crawl = throw.corrected_ghost_angles(balls[0], balls[1][None], np.array([[1.3, 0.9]]),
                                         np.array([0.05]), REALISTIC)  # fmt: skip
    assert np.isnan(crawl).all()


def test_the_planner_offers_the_corrected_aims_at_every_power():
    balls = table()
    balls[8] = (1.5, 0.3)
    params = REALISTIC.with_values({"planner": {"angle_step_deg": 30.0}})
    t = planner._table(balls, "solids", params, None)
    c = planner.candidates(t, params)
    thrown = planner._thrown_ghost_angles(balls, t.legal, params)
    for p in range(3):
        offered = c.angles[(c.powers == p + 1) & ~c.on_grid]
        for a in thrown[p][np.isfinite(thrown[p])]:
            assert np.isclose(offered, a).any() or not throw_feasible(balls, a, params)


def throw_feasible(balls, angle, params) -> bool:
    from physics import robot

    return bool(robot.feasible(balls, np.array([angle]), params)[0])
