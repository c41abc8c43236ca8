"""The realistic collision responses: limits and invariants, and agreement with pooltool's own
default resolvers (skipped where pooltool's interpreter is absent)."""

import math
import os
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from physics.params import Params
from physics.sim import realistic as cr

POOLTOOL = Path(os.environ.get("POOLBOT_POOLTOOL_PYTHON", "/work/.venv-pooltool/bin/python"))
# Largest difference from pooltool, as a fraction of the incoming speed: the two solve the same
# equations (typically to 1e-14); pooltool rounds a slip time to the compression's end or the
# collision's end where its regime test is within np.isclose of the boundary.
AGREE_REL = 1e-6
EXACT = 1e-12  # m/s: limits that hold exactly up to rounding


def consts(**physics):
    return cr.realistic_consts(Params().with_values({"physics": physics}))


def energy(v, w, R):
    """Kinetic energy per unit mass of a ball: ½v² + ½·(2/5)R²ω²."""
    v, w = np.asarray(v), np.asarray(w)
    return 0.5 * v @ v + 0.2 * R * R * w @ w


def unit(a):
    return jnp.array([math.cos(a), math.sin(a)])


def test_head_on_stun_shot_has_no_throw_and_stops_the_cue_ball():
    k = consts()
    v1, w1, v2, w2 = cr.ball_ball(k, jnp.array([2.0, 0.0]), jnp.zeros(3), jnp.zeros(2),
                                  jnp.zeros(3), unit(0.0))  # fmt: skip
    e = float(k.e_ball)
    assert abs(float(v2[1])) < EXACT and abs(float(v1[1])) < EXACT
    assert float(v2[0]) == pytest.approx(1.0 + e, abs=EXACT)
    assert float(v1[0]) == pytest.approx(1.0 - e, abs=EXACT)
    assert float(jnp.abs(w1).max()) < EXACT and float(jnp.abs(w2).max()) < EXACT


def test_cut_shot_throws_the_object_ball_towards_the_cue_balls_path():
    # A stun 30° cut at 1 m/s: the object ball leaves a few degrees off the line of centres, on
    # the side the cue ball was heading (Alciatore: about 3° for a slow stun cut at 30°).
    k = consts()
    n = unit(math.radians(30))
    _, _, v2, w2 = cr.ball_ball(k, jnp.array([1.0, 0.0]), jnp.zeros(3), jnp.zeros(2),
                                jnp.zeros(3), n)  # fmt: skip
    throw = math.degrees(math.atan2(float(v2[1]), float(v2[0]))) - 30.0
    assert -5.0 < throw < -1.0  # clockwise of the line of centres, towards the cue's +x path
    assert abs(float(w2[2])) > 0.1  # side spin passed to the object ball
    slow, fast = (cr.ball_ball(k, jnp.array([s, 0.0]), jnp.zeros(3), jnp.zeros(2),
                               jnp.zeros(3), n)[2] for s in (0.5, 4.0))  # fmt: skip
    angle = lambda v: math.degrees(math.atan2(float(v[1]), float(v[0])))  # noqa: E731
    assert abs(angle(slow) - 30) > abs(angle(fast) - 30)  # throw is larger at low speed


def test_rolling_cue_ball_gives_the_object_ball_a_little_draw():
    k = consts()
    R = float(k.R)
    _, w1, v2, w2 = cr.ball_ball(k, jnp.array([1.0, 0.0]), jnp.array([0.0, 1.0 / R, 0.0]),
                                 jnp.zeros(2), jnp.zeros(3), unit(0.0))  # fmt: skip
    assert float(v2[0]) > 0 and float(w2[1]) < 0  # forward, spinning backwards
    assert float(w1[1]) < 1.0 / R  # the cue ball lost some of its topspin


def test_frictionless_limits_are_the_seed_model():
    k = consts(ball_friction_a=0.0, ball_friction_b=0.0, nose_friction=0.0,
               nose_height=Params().ball.radius)  # fmt: skip
    rng = np.random.default_rng(1)
    R = float(k.R)
    for _ in range(20):
        n = unit(rng.uniform(0, 2 * math.pi))
        v1, v2 = rng.normal(size=2), rng.normal(size=2) * 0.3
        w1, w2 = rng.normal(size=3) / R, rng.normal(size=3) / R
        vn = float((v1 - v2) @ n)
        out = cr.ball_ball(k, v1, w1, v2, w2, n)
        jump = 0.5 * (1 + float(k.e_ball)) * max(vn, 0.0) * np.asarray(n)
        np.testing.assert_allclose(out[0], v1 - jump, atol=EXACT)
        np.testing.assert_allclose(out[2], v2 + jump, atol=EXACT)
        np.testing.assert_allclose(out[1], w1, atol=EXACT / R)
        np.testing.assert_allclose(out[3], w2, atol=EXACT / R)
        v = -np.asarray(n) * abs(rng.normal()) + rng.normal() * np.array([-n[1], n[0]])
        vc, wc = cr.ball_cushion(k, v, w1, n)
        vn = float(v @ n)
        np.testing.assert_allclose(vc, v - (1 + float(k.e_cushion)) * vn * np.asarray(n),
                                   atol=EXACT)  # fmt: skip
        np.testing.assert_allclose(wc, w1, atol=EXACT / R)


def test_energy_never_increases():
    k = consts()
    R = float(k.R)
    rng = np.random.default_rng(2)
    for _ in range(60):
        n = unit(rng.uniform(0, 2 * math.pi))
        speed = rng.uniform(0.1, 5)
        v1 = speed * np.asarray(unit(rng.uniform(-1.4, 1.4) + math.atan2(n[1], n[0])))
        w1, w2 = rng.uniform(-2, 2, 3) * speed / R, rng.uniform(-1, 1, 3) * speed / R
        v2 = rng.uniform(-0.3, 0.3, 2) * speed
        before = energy(v1, w1, R) + energy(v2, w2, R)
        a, b, c, d = cr.ball_ball(k, v1, w1, v2, w2, n)
        assert energy(a, b, R) + energy(c, d, R) <= before * (1 + 1e-12)
        v = -speed * np.asarray(unit(math.atan2(n[1], n[0]) + rng.uniform(-1.45, 1.45)))
        for reach in (None, R + 0.02095):
            vc, wc = cr.ball_cushion(k, v, w1, n, reach=reach)
            assert energy(vc, wc, R) <= energy(v, w1, R) * (1 + 1e-12)
            assert float(vc @ n) > 0  # it leaves the cushion


def test_a_ball_leaving_the_cushion_is_not_touched():
    k = consts()
    v, w = jnp.array([0.3, 0.5]), jnp.array([1.0, 2.0, 3.0])
    vc, wc = cr.ball_cushion(k, v, w, unit(math.pi / 2))
    np.testing.assert_array_equal(vc, v)
    np.testing.assert_array_equal(wc, w)


def test_running_english_changes_the_angle_off_the_cushion():
    # Side spin about the vertical: the same path in, a different angle out.
    k = consts()
    n, v = unit(math.pi / 2), jnp.array([0.6, -1.0])
    plain, _ = cr.ball_cushion(k, v, jnp.zeros(3), n)
    running, _ = cr.ball_cushion(k, v, jnp.array([0.0, 0.0, -30.0]), n)
    reverse, _ = cr.ball_cushion(k, v, jnp.array([0.0, 0.0, 30.0]), n)
    assert float(running[0]) > float(plain[0]) > float(reverse[0])


@pytest.mark.skipif(not POOLTOOL.exists(), reason=f"no pooltool interpreter at {POOLTOOL}")
def test_agrees_with_pooltools_default_resolvers():
    from physics import collide_check

    diff = collide_check.compare(str(POOLTOOL), 90, 7, Params())
    assert diff["pooltool_errors"] == 0
    for kind in ("ball_ball", "cushion", "jaw"):
        assert diff[kind]["cases"] == 30
        assert diff[kind]["rel_max"] < AGREE_REL, (kind, diff[kind])
