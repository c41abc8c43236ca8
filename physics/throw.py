"""Throw-corrected ghost-ball aims: the cue-ball direction that sends an object ball at a pocket
under the model's ball–ball collision, not only under frictionless geometry.

With ball–ball friction (``physics.model = "realistic"``) an object ball leaves a little off the
line of centres (cut-induced throw, more at low speed and at half-ball cuts), and the spin the
friction gives it bends its path while it slides. The plain ghost ball (``2R`` behind the object
ball on its line to the pocket) then misses the pocket's middle by a fraction of a degree, which
on a long pot is most of the pocket. :func:`corrected_ghost_angles` finds, for every
(object ball, pocket, power), the line of centres whose *outcome* heads at the aim point:

1. the cue ball's state when it meets the object ball, in closed form from the motion laws of
   ``physics.sim.motion`` (launched centre-struck without spin, it slides at ``μ_s g``, its slip
   falling at ``7/2 μ_s g``, then rolls at ``μ_r g``);
2. the collision through the model's own ``ball_ball`` (``physics.sim.collisions.MODELS``), so
   the correction is the simulator's throw, not a separate fit;
3. the object ball's path after it: its slide (constant acceleration against its slip, until it
   rolls, ``Δv = −2/7 u``) and its roll, followed up to the pocket's distance;
4. the line of centres turned by the angle between that path and the aim point, and again
   (``ITERATIONS`` fixed-point steps: the throw changes slowly with the cut).

Cushions and other balls are ignored (the sweep simulates every candidate). One jit-compiled
call per iteration for every (ball, pocket, power), padded to a fixed shape.
"""

from __future__ import annotations

import math
from functools import cache

import jax
import jax.numpy as jnp
import numpy as np

from physics.params import Params

ITERATIONS = 3  # fixed-point steps of the line of centres
SLOTS = 16 * 6  # (ball, pocket) pairs per power in the padded batch


@cache
def _compiled_collide(model: str):
    from physics.sim.collisions import MODELS

    collide = MODELS[model].ball_ball
    return jax.jit(jax.vmap(collide, in_axes=(None, 0, 0, 0, 0, 0)))


def _consts(params: Params):
    from physics.sim.realistic import realistic_consts

    return realistic_consts(params)


def cue_at_contact(speed: np.ndarray, distance: np.ndarray, params: Params):
    """The centre-struck cue ball ``distance`` (m) after its launch at ``speed`` (m/s): its speed
    and its slip speed along its direction (``(…,)`` each; both 0 where it stopped first)."""
    ph = params.physics
    g = ph.gravity
    mu_s, mu_r = ph.sliding_friction, ph.rolling_friction
    t_slide = 2 * speed / (7 * mu_s * g)
    d_slide = speed * t_slide - 0.5 * mu_s * g * t_slide**2
    sliding = distance < d_slide
    disc = np.maximum(speed**2 - 2 * mu_s * g * np.minimum(distance, d_slide), 0.0)
    t = (speed - np.sqrt(disc)) / (mu_s * g)
    v_slide = speed - mu_s * g * t
    u_slide = speed - 3.5 * mu_s * g * t
    v_roll = np.sqrt(np.maximum((5 / 7 * speed) ** 2 - 2 * mu_r * g * (distance - d_slide), 0.0))
    v = np.where(sliding, v_slide, v_roll)
    u = np.where(sliding, np.maximum(u_slide, 0.0), 0.0)
    return v, u


def _object_heading(v2, u2, reach, params: Params):
    """Direction ``(…, 2)`` from the object ball's start to where it is after travelling about
    ``reach`` (m) from its velocity ``v2`` and slip ``u2`` just after the collision."""
    ph = params.physics
    g = ph.gravity
    mu_s = ph.sliding_friction
    su = np.linalg.norm(u2, axis=-1)
    uhat = u2 / np.maximum(su, 1e-12)[..., None]
    a = -mu_s * g * uhat  # while sliding
    t_slide = 2 * su / (7 * mu_s * g)
    sv = np.maximum(np.linalg.norm(v2, axis=-1), 1e-12)
    a_par = (a * v2).sum(-1) / sv
    # time to cover ``reach`` along the start direction while sliding (a_par < 0 slows it)
    disc = sv**2 + 2 * a_par * reach
    t_reach = np.where(disc > 0, (-sv + np.sqrt(np.maximum(disc, 0.0)))
                       / np.where(np.abs(a_par) > 1e-12, a_par, -1e-12), t_slide)  # fmt: skip
    t_reach = np.where(np.abs(a_par) > 1e-12, t_reach, reach / sv)
    t = np.clip(np.minimum(t_slide, t_reach), 0.0, None)[..., None]
    p = v2 * t + 0.5 * a * t**2
    v_end = v2 + a * t
    left = np.maximum(reach - np.linalg.norm(p, axis=-1), 0.0)[..., None]
    vhat = v_end / np.maximum(np.linalg.norm(v_end, axis=-1), 1e-12)[..., None]
    p = p + left * vhat
    return p / np.maximum(np.linalg.norm(p, axis=-1), 1e-12)[..., None]


def _rotate(x: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * x[..., 0] - s * x[..., 1], s * x[..., 0] + c * x[..., 1]], axis=-1)


def corrected_ghost_angles(cue: np.ndarray, obj: np.ndarray, aims: np.ndarray,
                           speeds: np.ndarray, params: Params) -> np.ndarray:  # fmt: skip
    """Cue-ball launch directions ``(P, G)`` (rad, ``[0, 2π)``) for ``G`` pairs of object-ball
    centre ``obj (G, 2)`` and aim point ``aims (G, 2)``, from the cue ball at ``cue (2,)``, at
    each launch speed of ``speeds (P,)``: the line of centres turned until the object ball's path
    through the model's collision heads at the aim point. NaN where the cut reaches 90° or the cue
    ball stops short."""
    from physics.sim.motion import slip, spin

    R = params.ball.radius
    G, P = len(obj), len(speeds)
    if G == 0:
        return np.zeros((P, 0))
    if G > SLOTS:
        raise ValueError(f"{G} (ball, pocket) pairs, at most {SLOTS}")
    to_aim = aims - obj
    reach = np.linalg.norm(to_aim, axis=-1)
    want = to_aim / np.maximum(reach, 1e-12)[:, None]
    n = np.broadcast_to(want, (P, G, 2)).copy()  # line of centres, cue ball -> object ball
    k = _consts(params)
    collide = _compiled_collide(params.physics.model)
    zeros3 = np.zeros((P * SLOTS, 3))
    zeros2 = np.zeros((P * SLOTS, 2))
    bad = np.zeros((P, G), bool)
    for _ in range(ITERATIONS):
        ghost = obj[None] - 2 * R * n
        to_ghost = ghost - cue
        dist = np.linalg.norm(to_ghost, axis=-1)
        a = to_ghost / np.maximum(dist, 1e-12)[..., None]
        v, u = cue_at_contact(np.asarray(speeds, float)[:, None], dist, params)
        bad = ((a * n).sum(-1) <= 1e-3) | (v <= 1e-6)
        v1, u1 = v[..., None] * a, u[..., None] * a
        w1 = np.asarray(spin(jnp.asarray(v1), jnp.asarray(u1), jnp.zeros((P, G)), R))
        pad = lambda x, fill: np.concatenate(  # noqa: E731
            [x, np.broadcast_to(fill, (P, SLOTS - G, x.shape[-1]))], axis=1
        ).reshape(P * SLOTS, -1)
        out = collide(k, pad(v1, 0.0), pad(w1, 0.0), zeros2, zeros3,
                      pad(n, np.array([1.0, 0.0])))  # fmt: skip
        v2 = np.asarray(out[2]).reshape(P, SLOTS, 2)[:, :G]
        w2 = np.asarray(out[3]).reshape(P, SLOTS, 3)[:, :G]
        u2 = np.asarray(slip(jnp.asarray(v2), jnp.asarray(w2), R))
        heading = _object_heading(v2, u2, reach[None], params)
        miss = np.arctan2(heading[..., 0] * want[..., 1] - heading[..., 1] * want[..., 0],
                          (heading * want).sum(-1))  # fmt: skip
        n = _rotate(n, np.where(bad, 0.0, miss))
    ghost = obj[None] - 2 * R * n
    to_ghost = ghost - cue
    angle = np.mod(np.arctan2(to_ghost[..., 1], to_ghost[..., 0]), 2 * math.pi)
    return np.where(bad, np.nan, angle)
