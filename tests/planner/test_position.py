"""The cheap ghost-ball estimate of the next pot's chance."""

import math

import numpy as np
import pytest

from physics import position
from physics.params import Params

P = Params()
R = P.ball.radius
ANGLE = 1e-9  # rad: aim is plain geometry


def table(**balls):
    out = np.full((16, 2), np.nan)
    for name, xy in balls.items():
        out[int(name[1:])] = xy
    return out


def chance(balls, targets):
    mask = np.zeros(16, bool)
    mask[list(targets)] = True
    c, a = position.pot_chances(balls[None], mask[None], P)
    return c[0], a[0]


def test_short_straight_pot_is_nearly_certain_and_aimed_at_the_ghost_ball():
    aims = position.pocket_aims(P)[0]
    obj = aims[3] - 0.25 * np.array([1, 1]) / math.sqrt(2)
    cue = obj - 0.2 * np.array([1, 1]) / math.sqrt(2)
    c, a = chance(table(b0=cue, b1=obj), [1])
    assert c[1, 3] > 0.95
    assert a[1, 3] == pytest.approx(math.pi / 4, abs=ANGLE)


def test_chance_falls_with_distance_and_cut():
    aims = position.pocket_aims(P)[0]
    d = np.array([1, 1]) / math.sqrt(2)
    obj = aims[3] - 0.3 * d
    near = chance(table(b0=obj - 0.2 * d, b1=obj), [1])[0][1, 3]
    far = chance(table(b0=obj - 0.8 * d, b1=obj), [1])[0][1, 3]
    cut = chance(table(b0=obj - 0.2 * np.array([1.0, 0.0]), b1=obj), [1])[0][1, 3]
    assert near > far > 0 and near > cut > 0


def test_blocked_paths_and_non_targets_have_no_chance():
    cue, obj = np.array([0.5, 0.46]), np.array([1.0, 0.46])
    aims = position.pocket_aims(P)[0]
    c, _ = chance(table(b0=cue, b1=obj, b2=(0.75, 0.46)), [1])
    to = (aims - obj) / np.linalg.norm(aims - obj, axis=1, keepdims=True)
    ghost_dirs = (obj - 2 * R * to) - cue
    assert all(c[1, k] == 0 for k in range(6) if abs(ghost_dirs[k, 1]) < 0.05)
    assert (chance(table(b0=cue, b1=obj), [2])[0][1] == 0).all()


def test_easiest_pot_and_position_value_agree():
    balls = table(b0=(0.5, 0.46), b1=(1.4, 0.46), b2=(1.6, 0.2))
    b, k, angle, p = position.easiest_pot(balls, {1, 2}, P)
    mask = np.zeros(16, bool)
    mask[[1, 2]] = True
    assert b in (1, 2) and 0 <= k < 6 and 0 <= angle < 2 * math.pi
    assert position.position_value(balls[None], mask[None], P)[0] == pytest.approx(p)


def test_no_cue_ball_or_no_pockets_is_worth_nothing():
    balls = table(b1=(1.4, 0.46))
    mask = np.zeros(16, bool)
    mask[1] = True
    assert position.position_value(balls[None], mask[None], P)[0] == 0
    closed = P.with_values({"table": {"corner_mouth": 0, "side_mouth": 0}})
    balls[0] = (0.5, 0.46)
    assert position.position_value(balls[None], mask[None], closed)[0] == 0
