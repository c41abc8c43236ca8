"""Collision responses a real table obeys: ball–ball friction and a cushion nose above the centre.

Pure JAX functions for one collision, in the kernel's collision signature (``k`` any object with
the fields of :class:`RealisticConsts`; ``v`` a ball's (2,) table-plane velocity, m/s; ``w`` its
(3,) angular velocity, rad/s, z up; ``n`` a (2,) unit normal)::

    ball_ball(k, v1, w1, v2, w2, n) -> (v1, w1, v2, w2)   # n: ball 1 -> ball 2
    ball_cushion(k, v, w, n) -> (v, w)                    # n: the cushion's inward normal

Both are the models pooltool 0.6.0 uses by default (``physics/resolve/resolver.py``,
``default_resolver``), written here from their equations:

**Ball–ball** (pooltool ``FrictionalInelastic``; Alciatore, *TP A-5, A-6, A-14*). The normal
velocities exchange with restitution ``e_b`` (``C_Rb``). At the contact point the balls' surfaces
slide past each other at ``s = (v1 − v2)_t + ω1 × Rn − ω2 × (−Rn)`` (its normal part left out: a
vector in the tangent plane, which has a vertical part from top or back spin). Friction of the
measured ball pair ``μ(|s|) = a + b·e^(−c|s|)`` (Alciatore's fit, a = 9.951e-3, b = 0.108,
c = 1.088 s/m) acts against ``s`` with the impulse (per unit mass) ``J = min(μ · e_b·|Δv_n|,
|s|/7)``: ``e_b·|Δv_n|`` is the balls' normal separation speed after the contact, as in
pooltool's model (not the normal impulse ``(1+e_b)/2 · |Δv_n|``), and ``|s|/7`` is where the
surfaces stop sliding (the no-slip case). Ball 1 gets ``Δv = −J ŝ`` (its vertical part is
dropped, the balls stay on the cloth), ball 2 the opposite, and both the same spin change
``Δω = (5 / 2R) n × Δv`` (sphere: ``m R² · 2/5``). The result is cut-induced throw (the object
ball leaves a little off the line of centres, more at low speed), spin passed to the object
ball (side spin from a cut, draw from a rolling cue ball), spin-induced throw from side spin.
With ``a = b = 0`` it is the seed's frictionless collision exactly.

**Cushion** (pooltool ``StrongeCompliantLinear`` / ``…Circular`` with ``omega_ratio = 1.8``;
Stronge, *Impact Mechanics*, 2nd ed., §5, the compliant collinear model). The cushion touches
the ball on its nose, ``h`` above the cloth (pooltool: 0.64 × 2R = 36.6 mm; WPA 62.5–64.5 %), so
the contact normal tilts down from the nose into the ball: ``n₃ ∝ (d·n, R − h)``, ``d = R`` for a
straight cushion (``d = R + r_jaw`` for a rounded jaw of radius ``r_jaw``). The contact point's
velocity ``v_c = v + ω × (−R n₃)`` is split into its normal part ``v_n0 < 0`` and its tangential
slip ``|v_t0|`` along a fixed direction. The collision is a normal spring and a tangential spring
(frequency ratio ``ω_t/ω_n = 1.8``), restitution ``e_c`` on the normal impulse and Coulomb
friction ``μ_c`` (pooltool ``f_c`` = 0.2). Its three regimes by ``x = v_t0/v_n0``:

- gross slip (``x > μ((1+e)β − η²/e)``, ``β = 7/2``, ``η² = β/1.8²``): the slip never stops,
  ``Δv_t = μ(1+e)|v_n0|`` against it;
- initial stick (``x < μη²``): the tangential spring holds, then slips from a time found by
  bisection;
- slip–stick–slip (between): it slides, sticks at a closed-form time, slips again from a time
  found by bisection.

The normal velocity becomes ``−e v_n0``; the tangential impulse also changes the spin
(``Δω = (5/2R)(−n₃) × Δv_t``), and the vertical velocity is dropped, as pooltool does. With
``μ_c = 0`` and ``h = R`` it is the seed's cushion (normal × −e, parallel and spin kept).

Agreement with pooltool's own resolvers for the same inputs: ``physics/pooltool_collide_ref.py``
(run by pooltool's interpreter) and ``tests/physics/test_collide_realistic.py``. ``physics.sim``
selects them with ``physics.model = "realistic"`` (``physics.sim.collisions.MODELS``).

**Pooltool's default pocket table** (``objects/table/collection.py``, "7 Ft Showood"), which a
"same geometry" comparison needs poolbot to model: cushion noses at height ``h`` = 36.6 mm;
corner pocket mouth 0.118 m across (the cut removes ``0.118/√2`` of each rail), its facings turned
5.3° from the 45° cut line (so they open towards the pocket), the rail ends rounded with a jaw
radius of 20.95 mm; the corner pocket a circle of radius 62 mm whose centre lies 41.7 mm behind
the rails' corner point along the diagonal (a ball is gone when its centre enters it). Side
pocket mouth 0.137 m, facings at 7.14° from the rail normal, jaw radius 7.95 mm, pocket radius
64.5 mm centred 68.5 mm behind the rail line. Facings reach 2 inches (cushion width 50.8 mm)
back. So poolbot's real pocket geometry needs, per pocket kind: mouth width, facing angle, jaw
radius, pocket (drop) radius and depth, and the nose height — table parameters, not physics.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

BETA_T = 3.5  # tangential inverse-mass coefficient of a solid sphere on a half space (1 + 5/2)
BETA_N = 1.0
ROOT_BISECTIONS = 3  # halvings of the slip-time bracket (~1.4 wide) before Newton's steps
ROOT_NEWTON = 5  # safeguarded Newton steps: quadratic convergence to float64 precision
TINY = 1e-12


class RealisticConsts(NamedTuple):
    """The numbers the realistic responses read (the kernel's ``Consts`` carries the same)."""

    R: jax.Array  # ball radius, m
    e_ball: jax.Array  # ball-ball restitution
    e_cushion: jax.Array  # ball-cushion restitution
    bb_a: jax.Array  # Alciatore ball-ball friction fit mu = a + b exp(-c |s|)
    bb_b: jax.Array
    bb_c: jax.Array  # s/m
    mu_nose: jax.Array  # ball-cushion friction at the nose
    h_nose: jax.Array  # nose height above the cloth, m
    omega_ratio: jax.Array  # Stronge's tangential / normal frequency ratio, in (1, 2)


def realistic_consts(params) -> RealisticConsts:
    b, ph = params.ball, params.physics
    f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    return RealisticConsts(
        R=f(b.radius), e_ball=f(ph.restitution_ball), e_cushion=f(ph.restitution_cushion),
        bb_a=f(ph.ball_friction_a), bb_b=f(ph.ball_friction_b), bb_c=f(ph.ball_friction_c),
        mu_nose=f(ph.nose_friction), h_nose=f(ph.nose_height),
        omega_ratio=f(ph.cushion_omega_ratio),
    )  # fmt: skip


def _cross(a, b):
    return jnp.stack([
        a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0],
    ])  # fmt: skip


def _safe_div(a, b):
    return a / jnp.where(jnp.abs(b) > TINY, b, TINY)


def ball_friction(k, slip_speed):
    """Alciatore's ball-ball friction ``a + b·exp(−c·|s|)`` at surface slip speed ``|s|``, m/s."""
    return k.bb_a + k.bb_b * jnp.exp(-k.bb_c * slip_speed)


def ball_ball(k, v1, w1, v2, w2, n):
    """Frictional inelastic collision of equal balls; ``n`` (2,) unit, from ball 1 to ball 2."""
    t = jnp.stack([-n[1], n[0]])
    v1n, v1t, v2n, v2t = v1 @ n, v1 @ t, v2 @ n, v2 @ t
    # Spin in the (n, t, z) frame; its n part (about the line of centres) is untouched.
    w1n, w1t, w2n, w2t = w1[:2] @ n, w1[:2] @ t, w2[:2] @ n, w2[:2] @ t
    e = k.e_ball
    v1n_f = 0.5 * ((1.0 - e) * v1n + (1.0 + e) * v2n)
    v2n_f = 0.5 * ((1.0 + e) * v1n + (1.0 - e) * v2n)
    separation = jnp.abs(v2n_f - v1n_f)
    # Surface slip of ball 1's contact point against ball 2's, in (t, z).
    s_t = v1t - v2t + k.R * (w1[2] + w2[2])
    s_z = -k.R * (w1t + w2t)
    s = jnp.sqrt(s_t * s_t + s_z * s_z)
    impulse = jnp.minimum(ball_friction(k, s) * separation, s / 7.0)
    d_t = -impulse * _safe_div(s_t, s)
    d_z = -impulse * _safe_div(s_z, s)
    d_t, d_z = jnp.where(s > TINY, d_t, 0.0), jnp.where(s > TINY, d_z, 0.0)
    # Spin change (5 / 2R) n x (d_t t + d_z z) = (5 / 2R) (-d_z t + d_t z), the same for both.
    dw_t, dw_z = -2.5 * d_z / k.R, 2.5 * d_t / k.R
    v1_f = v1n_f * n + (v1t + d_t) * t
    v2_f = v2n_f * n + (v2t - d_t) * t
    w1_f = jnp.concatenate([w1n * n + (w1t + dw_t) * t, (w1[2] + dw_z)[None]])
    w2_f = jnp.concatenate([w2n * n + (w2t + dw_t) * t, (w2[2] + dw_z)[None]])
    closing = v1n > v2n  # balls already parting are left alone
    return (jnp.where(closing, v1_f, v1), jnp.where(closing, w1_f, w1),
            jnp.where(closing, v2_f, v2), jnp.where(closing, w2_f, w2))  # fmt: skip


def _slip_root(f, lo, hi):
    """The root of ``f`` in ``[lo, hi]`` with ``f(lo) < 0 <= f(hi)`` (the slip times below).

    ``f(t)`` returns ``(f, f')``. A few bisections, then Newton steps kept inside the bracket
    (a step that would leave it bisects instead): float64 precision in a dozen evaluations.
    """
    for _ in range(ROOT_BISECTIONS):
        mid = 0.5 * (lo + hi)
        neg = f(mid)[0] < 0
        lo, hi = jnp.where(neg, mid, lo), jnp.where(neg, hi, mid)

    def newton(_, carry):
        t, lo, hi = carry
        ft, dft = f(t)
        lo, hi = jnp.where(ft < 0, t, lo), jnp.where(ft < 0, hi, t)
        step = t - ft / jnp.where(dft != 0, dft, 1.0)
        inside = (step >= lo) & (step <= hi) & (dft != 0)  # closed: a converged step stays
        return jnp.where(inside, step, 0.5 * (lo + hi)), lo, hi

    t, _, _ = lax.fori_loop(0, ROOT_NEWTON, newton, (0.5 * (lo + hi), lo, hi))
    return t


def stronge_tangential(vt0, vn0, mu, e, omega_ratio):
    """Final tangential contact velocity of Stronge's compliant collinear collision.

    ``vt0 <= 0`` the tangential slip (along the direction it has), ``vn0 < 0`` the normal
    approach, of a sphere on a half space (``β_t = 7/2``, ``β_n = 1``). Time is in units of
    ``1/ω_n`` (the result depends only on the frequency ratio).
    """
    B = BETA_T / BETA_N
    eta2 = B / omega_ratio**2
    w_t = omega_ratio  # ω_t / ω_n
    t_c = 0.5 * math.pi  # end of compression
    t_f = (1.0 + e) * t_c  # end of the collision
    shift = 0.5 * math.pi * (1.0 - 1.0 / e)
    x = _safe_div(vt0, vn0)
    mu_s = jnp.maximum(mu, TINY)

    def phase_r(t):  # phase of the restitution half-wave
        return t / e + shift

    gross = (x > mu * ((1.0 + e) * B - eta2 / e)) | (mu <= TINY)
    initial_stick = x < mu * eta2
    vt_gross = vt0 - mu * vn0 * B * (1.0 + e)

    # Slip, stick at t_s (closed form), slip again; or (initial stick) stick from t_s = 0.
    compressing = x <= mu * B
    arg_c = jnp.clip((x / mu_s - B) / (eta2 - B), -1.0, 1.0)
    arg_r = jnp.clip((x / mu_s - B) / (eta2 / e - e * B), -1.0, 1.0)
    t_s = t_c * jnp.where(
        compressing, (2.0 / math.pi) * jnp.arccos(arg_c),
        (2.0 / math.pi) * (jnp.arccos(arg_r) - shift) * e,
    )  # fmt: skip
    phase_s = jnp.where(t_s <= t_c, t_s, phase_r(t_s))
    u_s = -mu * vn0 * eta2 * jnp.sin(phase_s)
    v_s = vt0 - mu * B * vn0 * (1.0 - jnp.where(t_s <= t_c, 1.0, e) * jnp.cos(phase_s))
    # Initial stick: the tangential spring holds from the start, with no stretch and the
    # initial slip velocity.
    t_s = jnp.where(initial_stick, 0.0, t_s)
    u_s = jnp.where(initial_stick, 0.0, u_s)
    v_s = jnp.where(initial_stick, vt0, v_s)
    scale = _safe_div(1.0, mu_s * vn0)

    # It slips again when the spring's force reaches mu times the normal force: one bisection
    # for whichever stick regime this is.
    def f_slip(t):
        c, sn = jnp.cos(w_t * (t - t_s)), jnp.sin(w_t * (t - t_s))
        spring = scale * (u_s * c - v_s / w_t * sn)
        d_spring = scale * (-u_s * w_t * sn - v_s * c)
        ph = phase_r(t)
        value = jnp.abs(spring) - eta2 * jnp.sin(ph)
        return value, jnp.sign(spring) * d_spring - eta2 * jnp.cos(ph) / e

    t_slip = _slip_root(f_slip, jnp.maximum(t_c, t_s), t_f)
    tau = t_slip - t_s
    vt_stick = (
        w_t * u_s * jnp.sin(w_t * tau) + v_s * jnp.cos(w_t * tau)
        + B * mu * vn0 * e * (1.0 + jnp.cos(phase_r(t_slip)))
    )  # fmt: skip
    return jnp.where(gross, vt_gross, vt_stick)


def ball_cushion(k, v, w, n, reach=None):
    """Ball on a cushion nose ``h_nose`` high; ``n`` (2,) its inward normal in the table plane.

    ``reach``: the horizontal distance from the touching edge to the ball's centre (``R`` for a
    straight cushion, the default; ``R + r_jaw`` for a rounded jaw).
    """
    d = k.R if reach is None else reach
    n3 = jnp.stack([d * n[0], d * n[1], k.R - k.h_nose])
    n3 = n3 / jnp.sqrt(n3 @ n3)
    v3 = jnp.concatenate([v, jnp.zeros(1)])
    vc = v3 + _cross(w, -k.R * n3)
    vn0 = vc @ n3
    tang = vc - vn0 * n3
    slip = jnp.sqrt(tang @ tang)
    t3 = -tang / jnp.where(slip > TINY, slip, 1.0)  # pooltool's convention: v_t0 = -|slip| <= 0
    approaching = vn0 < 0
    vn0_s = jnp.where(approaching, vn0, -1.0)
    vt0 = jnp.where(approaching, -slip, 0.0)
    vt_f = stronge_tangential(vt0, vn0_s, k.mu_nose, k.e_cushion, k.omega_ratio)
    dvn = -(1.0 + k.e_cushion) * vn0_s / BETA_N
    dvt = jnp.where(slip > TINY, (vt_f - vt0) / BETA_T, 0.0)
    v3_f = v3 + dvn * n3 + dvt * t3
    w_f = w + (2.5 / k.R) * _cross(-n3, dvt * t3)
    return jnp.where(approaching, v3_f[:2], v), jnp.where(approaching, w_f, w)
