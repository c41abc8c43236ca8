"""Motion laws between events: each ball's accelerations in its mode, when its mode changes,
and its state at any later time in closed form.

A ball's spin enters through the slip velocity ``u`` of its contact point with the cloth,
``u = v + ω × (−R ẑ) = (v_x − R ω_y, v_y + R ω_x)`` (``slip`` / ``spin``), and its spin about
the vertical ``w_z``. Modes:

- ``GONE`` (absent or pocketed), ``STILL``;
- ``ROLLING`` (``u = 0``): ``a = −μ_r g v̂``, at rest after ``|v| / (μ_r g)``;
- ``SLIDING``: ``a = −μ_s g û`` and ``du/dt = −(7/2) μ_s g û``, rolling after ``2|u| / (7 μ_s g)``.

``w_z`` decays linearly to 0 at ``5 μ_sp g / (2R)`` in every mode (pooltool's spinning law). It
does not bend the centre's path in this model, so it has no event of its own: ``advance``
evaluates it in closed form at each event time.
"""

from __future__ import annotations

import jax.numpy as jnp

from physics.roots import INF
from physics.sim.state import GONE, ROLLING, SLIDING, STILL, Consts, State

SPEED_EPS = 1e-9  # m/s: below this a velocity or slip is zero
# A slip this small ends at once, in the state its sliding phase would end in (a slip of
# 1e-4 m/s lasts 15 µs and moves the ball 1 nm): it spares thousands of sub-microsecond events
# when a slowly rolling ball grazes a resting one. Two balls still separate after such a
# contact (for restitution above 0.4, and always under the elastic repeat rule of apply).
U_SNAP = 1e-4  # m/s


def norm(x):
    """``|x|`` over the last axis (2)."""
    return jnp.sqrt(x[..., 0] ** 2 + x[..., 1] ** 2)


def unit(x):
    """``x / |x|`` over the last axis (2), 0 for a zero vector."""
    n = norm(x)[..., None]
    return jnp.where(n > 0, x / jnp.where(n > 0, n, 1.0), 0.0)


def spin(v, u, w_z, R):
    """Angular velocity ``(..., 3)`` (rad/s) of a ball with velocity ``v`` and slip ``u``
    ``(..., 2)`` and vertical spin ``w_z`` ``(...)``."""
    return jnp.stack([(u[..., 1] - v[..., 1]) / R, (v[..., 0] - u[..., 0]) / R, w_z], axis=-1)


def slip(v, w, R):
    """Slip velocity ``(..., 2)`` of the contact point: ``u = v + ω × (−R ẑ)``."""
    return jnp.stack([v[..., 0] - R * w[..., 1], v[..., 1] + R * w[..., 0]], axis=-1)


def slip_after(u, v, w, v_new, w_new, R):
    """The slip after a collision changed ``(v, w)`` to ``(v_new, w_new)``, as a change of the
    slip before it (a collision that keeps the spin changes ``u`` by exactly ``Δv``)."""
    return u + (v_new - v) + (slip(jnp.zeros_like(v), w_new, R) - slip(jnp.zeros_like(v), w, R))


def accelerations(k: Consts, v, u, mode):
    """Centre and slip accelerations of each ball in its mode: ``(a_v, a_u)``, each ``(..., 2)``."""
    slide = (mode == SLIDING)[..., None]
    roll = (mode == ROLLING)[..., None]
    a_slide = -k.mu_s * k.g * unit(u)
    a_v = jnp.where(slide, a_slide, jnp.where(roll, -k.mu_r * k.g * unit(v), 0.0))
    a_u = jnp.where(slide, 3.5 * a_slide, 0.0)
    return a_v, a_u


def transition_delay(k: Consts, v, u, mode):
    """Time from now to each ball's next mode change (inf when still or gone)."""
    slide = 2.0 * norm(u) / (7.0 * k.mu_s * k.g)
    roll = norm(v) / (k.mu_r * k.g)
    return jnp.where(mode == SLIDING, slide, jnp.where(mode == ROLLING, roll, INF))


def spin_decay(k: Consts, w_z, dt):
    """Vertical spin ``dt`` later: towards 0 at ``5 μ_sp g / (2R)``, never past it."""
    drop = 2.5 * k.mu_sp * k.g / k.R * dt
    return jnp.sign(w_z) * jnp.maximum(jnp.abs(w_z) - drop, 0.0)


def settle(v, u):
    """End a negligible slip now, as its sliding phase would end: rolling, ``Δv = −2/7 u``."""
    tiny_slip = (norm(u) < U_SNAP)[..., None]
    v = jnp.where(tiny_slip, v - (2.0 / 7.0) * u, v)
    return v, jnp.where(tiny_slip, 0.0, u)


def mode_of(v, u, present):
    """Mode of each ball from its velocity and slip."""
    moving = norm(v) > SPEED_EPS
    slipping = norm(u) > SPEED_EPS
    return jnp.where(
        ~present, GONE, jnp.where(slipping, SLIDING, jnp.where(moving, ROLLING, STILL))
    )


def positions_at(k: Consts, s: State, tau):
    """Centres ``(T, 16, 2)`` at ``tau`` (T,) seconds after ``s.t`` along the current parabolas
    (valid up to the next event)."""
    a_v, _ = accelerations(k, s.v, s.u, s.mode)
    return s.r[None] + s.v[None] * tau[:, None, None] + (
        0.5 * a_v[None] * (tau * tau)[:, None, None]
    )


def advance(k: Consts, s: State, t_new) -> State:
    """Every ball along its parabola to ``t_new``."""
    dt = t_new - s.t
    a_v, a_u = accelerations(k, s.v, s.u, s.mode)
    r = s.r + s.v * dt + 0.5 * a_v * dt * dt
    return s._replace(
        t=t_new, r=r, v=s.v + a_v * dt, u=s.u + a_u * dt, w_z=spin_decay(k, s.w_z, dt)
    )
