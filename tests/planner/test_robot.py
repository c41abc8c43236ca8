"""Mechanical constraints: striker placement, gantry reach and striker footprint."""

import math

import numpy as np
import pytest

from physics import robot
from physics.params import Params

P = Params()
R = P.ball.radius
EXACT = 1e-12  # m: placement is plain geometry


def table(cue, **others):
    balls = np.full((16, 2), np.nan)
    balls[0] = cue
    for name, xy in others.items():
        balls[int(name[1:])] = xy
    return balls


def test_tip_sits_behind_the_cue_ball_at_the_standoff():
    s = robot.shot(np.array([0.9, 0.4]), math.pi / 2, 2, P)
    assert s.x == pytest.approx(0.9, abs=EXACT)
    assert s.y == pytest.approx(0.4 - R - P.machine.standoff, abs=EXACT)
    assert s.power == 2 and 0 <= s.angle < 2 * math.pi


def test_negative_angle_is_normalised():
    assert 0 <= robot.shot(np.array([0.9, 0.4]), -1e-18, 1, P).angle < 2 * math.pi


def test_a_ball_just_behind_the_cue_ball_blocks_only_shots_away_from_it():
    balls = table((0.9, 0.4), b1=(0.9 - 2 * R - 0.01, 0.4))
    ok = robot.feasible(balls, np.array([0.0, math.pi, math.pi / 2]), P)
    assert ok.tolist() == [False, True, True]


def test_cue_ball_on_a_rail_cannot_be_struck_away_from_it():
    balls = table((0.9, R))
    ok = robot.feasible(balls, np.array([math.pi / 2, 0.0, -math.pi / 2 + 0.3]), P)
    assert ok.tolist() == [False, True, True]


def test_gantry_range_limits_reach():
    p = P.with_values({"machine": {"x_range": [0.5, 1.848]}})
    balls = table((0.5 + 0.5 * R, 0.4))
    assert robot.feasible(balls, np.array([math.pi, 0.0]), p).tolist() == [True, False]


def test_batched_states_agree_with_one_at_a_time():
    rng = np.random.default_rng(1)
    states = np.stack(
        [table(rng.uniform(0.1, 0.8, 2), b3=rng.uniform(0.1, 0.8, 2)) for _ in range(5)]
    )
    angles = rng.uniform(0, 2 * math.pi, (5, 7))
    together = robot.feasible(states, angles, P)
    alone = np.stack([robot.feasible(s, a, P) for s, a in zip(states, angles, strict=True)])
    assert (together == alone).all()
