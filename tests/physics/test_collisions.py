"""Collision responses (one signature per kind, chosen by physics.model), the slip–spin
conversion, and the vertical spin w_z carried through a shot."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from physics import sim
from physics.errors import BadInput
from physics.params import Params
from physics.sim import collisions, motion
from physics.trace import trace

EXACT = 1e-12  # round-off of a few float64 operations
SPIN_TOL = 1e-9  # rad/s


def consts(**physics_values):
    return sim.make_consts(Params().with_values({"physics": physics_values}))


def test_slip_and_spin_convert_both_ways():
    k = consts()
    v = jnp.array([0.7, -0.2])
    w = jnp.array([3.0, -5.0, 11.0])
    u = motion.slip(v, w, k.R)
    # u = v + ω × (−R ẑ) = (v_x − R ω_y, v_y + R ω_x)
    assert np.allclose(u, [0.7 + 5.0 * float(k.R), -0.2 + 3.0 * float(k.R)], atol=EXACT)
    assert np.allclose(motion.spin(v, u, w[2], k.R), w, atol=EXACT)
    rolling = motion.spin(v, jnp.zeros(2), 0.0, k.R)  # rolling: u = 0
    assert np.allclose(motion.slip(v, rolling, k.R), 0.0, atol=EXACT)


def test_seed_ball_ball_exchanges_normal_components_and_keeps_spin():
    k = consts()
    v1, v2 = jnp.array([1.0, 0.3]), jnp.array([0.0, 0.0])
    w1, w2 = jnp.array([1.0, 2.0, 3.0]), jnp.array([0.0, 0.0, -4.0])
    n = jnp.array([1.0, 0.0])
    a1, b1, a2, b2 = collisions.seed_ball_ball(k, v1, w1, v2, w2, n)
    e = float(k.e_ball)
    assert np.allclose(a1, [(1 - e) / 2, 0.3], atol=EXACT)
    assert np.allclose(a2, [(1 + e) / 2, 0.0], atol=EXACT)
    assert np.allclose(a1 + a2, v1 + v2, atol=EXACT)  # momentum
    assert float(jnp.sum(a1**2 + a2**2)) <= float(jnp.sum(v1**2 + v2**2))  # energy
    assert np.array_equal(b1, w1) and np.array_equal(b2, w2)


def test_seed_cushion_reflects_the_normal_component():
    k = consts()
    v, w = jnp.array([-1.0, 0.5]), jnp.array([0.0, 0.0, 7.0])
    v2, w2 = collisions.seed_ball_cushion(k, v, w, jnp.array([1.0, 0.0]))
    assert np.allclose(v2, [float(k.e_cushion), 0.5], atol=EXACT)
    assert np.array_equal(w2, w)


def test_vertical_spin_decays_linearly_and_never_reverses():
    k = consts()
    rate = 5 * float(k.mu_sp) * float(k.g) / (2 * float(k.R))
    assert float(motion.spin_decay(k, jnp.array(10.0), 0.1)) == pytest.approx(10 - rate * 0.1)
    assert float(motion.spin_decay(k, jnp.array(-10.0), 0.1)) == pytest.approx(-10 + rate * 0.1)
    assert float(motion.spin_decay(k, jnp.array(1.0), 10.0)) == 0.0


def test_vertical_spin_rides_through_a_shot_in_closed_form():
    p = Params().with_values({"physics": {"model": "seed"}})  # its cushion keeps the spin
    k = sim.make_consts(p)
    balls = np.full((16, 2), np.nan)
    balls[0] = (0.4, 0.46)
    s = sim.initial_state(k, jnp.asarray(balls), 0.0, 1.0)
    w0 = 300.0  # rad/s: outlasts the shot, which bounces off the far cushion
    s = s._replace(w_z=s.w_z.at[0].set(w0))
    s, _ = jax.jit(lambda k, s: sim.run(k, s, 200))(k, s)
    rate = 5 * p.physics.spinning_friction * p.physics.gravity / (2 * p.ball.radius)
    assert float(s.rest_time) * rate < w0  # still spinning at rest
    assert float(s.w_z[0]) == pytest.approx(w0 - rate * float(s.rest_time), abs=SPIN_TOL)
    assert int(s.events) >= 3  # slide end, cushion, ... : it went through collisions


def test_unknown_model_is_bad_input_with_the_known_names():
    with pytest.raises(BadInput) as e:
        consts(model="realistic-someday")
    assert "seed" in e.value.hint


def test_a_model_plugs_in_by_name(monkeypatch):
    """A model registered beside the seed's is used for that name (a dead cushion stops the
    ball), chosen when the simulator is traced."""

    def dead_cushion(k, v, w, n, reach):
        return jnp.zeros_like(v), w

    monkeypatch.setitem(
        collisions.MODELS, "dead", collisions.Model(collisions.seed_ball_ball, dead_cushion)
    )
    p = Params().with_values({"physics": {"model": "dead"}})
    assert sim.make_consts(p).model == "dead"
    balls = np.full((16, 2), np.nan)
    balls[0] = (1.6, 0.46)
    events = trace(balls, 0.0, 2.0, p)
    wall = next(e for e in events if e.kind == "wall")
    assert np.allclose(wall.v[0], 0.0)
    seed = trace(balls, 0.0, 2.0, Params())
    assert next(e for e in seed if e.kind == "wall").v[0, 0] < 0  # the seed cushion bounces
