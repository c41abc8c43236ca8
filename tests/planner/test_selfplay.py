"""Self-play's table handling and its baseline player (the full runs are the benchmark)."""

import math

import numpy as np
import pytest

from physics import position, selfplay, table_state
from physics.params import Params

P = Params()
R = P.ball.radius
ANGLE = 1e-9  # rad


def test_rack_is_a_valid_table_with_the_eight_in_the_middle():
    balls = selfplay.rack(P, np.random.default_rng(3))
    table_state.validate(balls, P)
    assert (~np.isnan(balls[:, 0])).all()
    centre = balls[1:].mean(axis=0)
    others = np.delete(balls[1:], 7, axis=0)
    assert np.linalg.norm(balls[8] - centre) < np.linalg.norm(others - centre, axis=1).min() + R


def test_free_spot_avoids_balls_and_respot_fills_the_cue_ball():
    balls = selfplay.rack(P, np.random.default_rng(0))
    balls[0] = np.nan
    spot = selfplay.free_spot(balls, selfplay.foot_spot(P), P)
    others = balls[~np.isnan(balls[:, 0])]
    assert np.linalg.norm(others - spot, axis=1).min() > 2 * R
    table_state.validate(selfplay.respot(balls, P), P)


def test_random_layouts_are_valid_and_seeded():
    a = selfplay.random_layout(np.random.default_rng(5), P, 4, 3)
    b = selfplay.random_layout(np.random.default_rng(5), P, 4, 3)
    table_state.validate(a, P)
    assert np.array_equal(a, b, equal_nan=True)
    assert (~np.isnan(a[:, 0])).sum() == 1 + 4 + 3 + 1


def test_baseline_aims_the_easiest_straight_pot():
    aim = position.pocket_aims(P)[0][3]
    d = np.array([1.0, 1.0]) / math.sqrt(2)
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1], balls[2] = aim - 0.55 * d, aim - 0.3 * d, (0.3, 0.5)
    angle, power, intent = selfplay.baseline_shot(balls, "solids", P)
    assert angle == pytest.approx(math.pi / 4, abs=ANGLE) and power == 2 and intent == "pot"


def test_baseline_without_a_pot_plays_the_nearest_clear_ball():
    balls = np.full((16, 2), np.nan)
    closed = P.with_values({"table": {"corner_mouth": 0.0, "side_mouth": 0.0}})
    balls[0], balls[3], balls[9] = (0.5, 0.46), (0.7, 0.46), (0.6, 0.46)
    balls[5] = (0.5, 0.2)
    angle, _, intent = selfplay.baseline_shot(balls, "solids", closed)
    # 3 is nearer but behind the 9
    assert angle == pytest.approx(3 * math.pi / 2, abs=ANGLE) and intent == "safety"


def test_baseline_cuts_the_ball_when_the_full_hit_is_blocked():
    balls = np.full((16, 2), np.nan)
    closed = P.with_values({"table": {"corner_mouth": 0.0, "side_mouth": 0.0}})
    balls[0], balls[3], balls[9] = (0.5, 0.46), (0.7, 0.46), (0.6, 0.46 + 1.5 * R)
    angle, _, _ = selfplay.baseline_shot(balls, "solids", closed)
    assert selfplay.first_hit(balls, angle, closed) == 3
    assert angle == pytest.approx(2 * math.pi - math.asin(0.6 * 2 * R / 0.2), abs=ANGLE)


def test_first_hit_is_the_nearest_ball_on_the_path():
    balls = np.full((16, 2), np.nan)
    balls[0], balls[4], balls[12] = (0.5, 0.46), (0.9, 0.46 + 1.9 * R), (1.2, 0.46)
    assert selfplay.first_hit(balls, 0.0, P) == 4
    assert selfplay.first_hit(balls, math.radians(-3.0), P) == 12
    assert selfplay.first_hit(balls, math.pi, P) == -1


def test_observed_table_is_valid_and_close_to_the_truth():
    balls = selfplay.rack(P, np.random.default_rng(1))
    seen = selfplay.observe(balls, P, np.random.default_rng(2))
    table_state.validate(seen, P)
    assert np.nanmax(np.abs(seen - balls)) < 6 * P.noise.position
