"""Collision responses: what a contact does to the velocities and spins of the balls in it.

One function per model, one signature, so that a realistic model (ball–ball friction, a
cushion whose nose is above the ball's centre) plugs in beside the seed's:

    ball_ball(k, v1, w1, v2, w2, n) -> (v1, w1, v2, w2)
    ball_cushion(k, v, w, n, reach) -> (v, w)   # cushions, jaws and facings

``v`` is a ball's ``(2,)`` velocity in the table plane (m/s), ``w`` its ``(3,)`` angular
velocity (rad/s; x, y, z with z up), ``n`` the ``(2,)`` unit normal: ball 1 → ball 2 for a
pair, the cushion's inward normal (into the table) for a cushion, jaw or facing; ``reach`` the
horizontal distance from the touching edge to the ball's centre (``R``; ``R + r`` at a jaw's
nose of radius ``r``: the realistic model tilts its contact normal by it); ``k`` the ``Consts``
(``k.e_ball`` is the restitution to use: the event stage sets it to 1 for a repeat contact).
The simulator's slip velocity ``u`` and ``w`` convert with ``physics.sim.motion.slip`` /
``spin``.

``MODELS`` maps the name of ``physics.model`` to its pair of responses. ``Consts.model`` is a
static field, so the choice is made when the simulator is traced and costs nothing at run time.

``seed`` (seed eqs. 1–3): between balls, the normal impulse with restitution ``C_Rb``, no
friction, every spin kept (a stun ball leaves at 90°, a rolling one follows through); at a
cushion or jaw, the normal component × ``−C_Rw``, the parallel one unchanged or, with
``cushion_friction > 0``, reduced by Coulomb friction ``μ_c``; spin kept.

``realistic`` (``physics.sim.realistic``, pooltool 0.6.0's default models): ball–ball friction
of Alciatore's measured μ(v) (throw, spin passed between balls) and Stronge's compliant cushion
with its nose ``nose_height`` above the cloth (friction ``nose_friction``); facings are the
same cushion, a jaw the same cushion round its nose of radius ``jaw_radius``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from physics.sim import realistic
from physics.sim.motion import norm, unit


class Model(NamedTuple):
    """The responses of one collision model."""

    ball_ball: object  # (k, v1, w1, v2, w2, n) -> (v1, w1, v2, w2)
    ball_cushion: object  # (k, v, w, n, reach) -> (v, w)


def seed_ball_ball(k, v1, w1, v2, w2, n):
    """Frictionless: the normal components exchange with restitution ``k.e_ball``."""
    vn = jnp.dot(v1 - v2, n)
    impulse = 0.5 * (1.0 + k.e_ball) * jnp.maximum(vn, 0.0) * n
    return v1 - impulse, w1, v2 + impulse, w2


def seed_ball_cushion(k, v, w, n, reach=None):
    """Normal component × ``−C_Rw``; parallel one kept, or reduced by friction ``μ_c`` (the
    contact's ``reach`` plays no part)."""
    vn = jnp.dot(v, n)
    vt = v - vn * n
    dv_n = -(1.0 + k.e_cushion) * jnp.minimum(vn, 0.0) * n
    friction = jnp.minimum(k.mu_cushion * (1.0 + k.e_cushion) * jnp.maximum(-vn, 0.0), norm(vt))
    return v + (dv_n - friction * unit(vt)), w


MODELS = {
    "seed": Model(seed_ball_ball, seed_ball_cushion),
    "realistic": Model(realistic.ball_ball, realistic.ball_cushion),
}
