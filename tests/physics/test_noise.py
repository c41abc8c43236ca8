"""Execution noise, perturbed observations and model variants (physics.noise)."""

import math

import numpy as np

from physics import noise, table_state
from physics.layouts import rack
from physics.params import Params

P = Params()
R = P.ball.radius
SAMPLES = 20_000
SPREAD_TOLERANCE = 0.03  # relative: 6 standard errors of the σ of 20 000 draws (0.5 %)


def test_execution_noise_is_seeded_and_has_the_configured_spread():
    angles, speeds = np.array([0.5, 6.2]), np.array([1.0, 3.0])
    a1, s1 = noise.executed(angles, speeds, P.noise, np.random.default_rng(7), samples=SAMPLES)
    a2, s2 = noise.executed(angles, speeds, P.noise, np.random.default_rng(7), samples=SAMPLES)
    assert np.array_equal(a1, a2) and np.array_equal(s1, s2)
    assert a1.shape == s1.shape == (2, SAMPLES)
    assert ((0 <= a1) & (a1 < 2 * math.pi)).all() and (s1 >= 0).all()
    wrapped = (a1 - angles[:, None] + math.pi) % (2 * math.pi) - math.pi  # 6.2 rad wraps past 2π
    sigma = math.radians(P.noise.angle_deg)
    assert np.allclose(wrapped.std(axis=1), sigma, rtol=SPREAD_TOLERANCE)
    assert np.allclose(np.abs(wrapped.mean(axis=1)), 0, atol=4 * sigma / math.sqrt(SAMPLES))
    rel = s1 / speeds[:, None] - 1
    assert np.allclose(rel.std(axis=1), P.noise.speed_rel, rtol=SPREAD_TOLERANCE)


def test_one_shot_and_a_wider_aim():
    a, s = noise.executed(1.0, 2.0, P.noise, np.random.default_rng(1))
    assert a.shape == s.shape == ()
    wide, _ = noise.executed(np.ones(SAMPLES), 2.0, P.noise, np.random.default_rng(2),
                             aim_scale=4.0)  # fmt: skip
    assert math.isclose(wide.std(), 4 * math.radians(P.noise.angle_deg), rel_tol=SPREAD_TOLERANCE)


def test_no_noise_plays_the_shot_as_aimed():
    exact = P.with_values({"noise": {"angle_deg": 0.0, "speed_rel": 0.0}}).noise
    a, s = noise.executed(np.array([7.0]), np.array([2.0]), exact, np.random.default_rng(0))
    assert np.allclose(a, 7.0 - 2 * math.pi) and np.allclose(s, 2.0)


def test_perturbed_tables_stay_valid_near_the_observed_one_with_the_configured_spread():
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1] = (0.5, 0.5), (1.0, 0.5)
    balls[2] = balls[1] + (2 * R, 0.0)  # touching: noise must not push them into each other
    balls[3] = (R, R + 0.3)  # on the cushion: noise must not push it off the cloth
    rng = np.random.default_rng(0)
    free = []
    for _ in range(400):
        t = noise.perturbed(balls, P.noise.position, rng, P)
        table_state.validate(t, P)
        assert np.array_equal(np.isnan(t), np.isnan(balls))
        assert np.linalg.norm(t[1] - t[2]) >= 2 * R - 1e-12 and t[3, 0] >= R
        free.append(t[0] - balls[0])  # the cue ball is free to move either way
    assert math.isclose(np.std(free), P.noise.position, rel_tol=0.1)  # 800 draws: σ within 2.5 %
    a = noise.perturbed(balls, P.noise.position, np.random.default_rng(3), P)
    b = noise.perturbed(balls, P.noise.position, np.random.default_rng(3), P)
    assert np.array_equal(a, b, equal_nan=True)


def test_a_racked_table_under_noise_keeps_its_balls_apart():
    balls = rack(P, np.random.default_rng(1))
    t = noise.perturbed(balls, 0.003, np.random.default_rng(5), P)
    d = np.linalg.norm(t[:, None] - t[None], axis=-1) + np.eye(16)
    seen = np.linalg.norm(balls[:, None] - balls[None], axis=-1) + np.eye(16)
    assert (d >= np.minimum(2 * R, seen) - 1e-12).all()


def test_model_variants_scale_the_table_constants_within_bounds():
    assert noise.model_variant(P, 0.0, np.random.default_rng(0)) is P
    a = noise.model_variant(P, 0.2, np.random.default_rng(4))
    assert a == noise.model_variant(P, 0.2, np.random.default_rng(4))  # seeded
    for key in ("sliding_friction", "rolling_friction", "restitution_cushion",
                "restitution_ball"):  # fmt: skip
        assert getattr(a.physics, key) != getattr(P.physics, key) and getattr(a.physics, key) > 0
    assert a.physics.restitution_cushion < 1 and a.physics.restitution_ball < 1
    assert a.physics.gravity == P.physics.gravity and a.table == P.table


def test_model_variants_spread_by_the_configured_sigma():
    rng = np.random.default_rng(9)
    ratios = [noise.model_variant(P, 0.05, rng).physics.sliding_friction
              / P.physics.sliding_friction for _ in range(400)]  # fmt: skip
    assert math.isclose(np.std(ratios), 0.05, rel_tol=0.15)  # 400 draws: σ within 3.5 % (1 σ)
