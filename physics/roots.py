"""Closed-form and bracketed roots for the event times of the simulator.

Between events every ball centre moves on a parabola ``r(t) = r0 + v t + ½ a t²``, so
- a centre reaching a line (cushion, pocket drop line) is the first root of a quadratic,
- a centre reaching a point or another centre at distance ``D`` is the first root of the quartic
  ``f(t) = |P0 + P1 t + P2 t²|² − D²``.

The quartic is solved exactly on ``[0, H]`` (H: the time both parabolas stay valid) without the
ill-conditioned closed form: the roots of ``f''`` (a quadratic) split ``[0, H]`` into pieces where
``f'`` is monotone; a bracketed Newton finds each root of ``f'``; those critical points split
``[0, H]`` into pieces where ``f`` is monotone, and a bracketed Newton finds the root in the first
piece where ``f`` falls from positive to non-positive. A grazing contact is therefore never missed,
and the result is the earliest contact, at float64 precision.

All functions are element-wise over any leading shape and branch-free (for ``vmap``/XLA).
"""

from __future__ import annotations

import jax.numpy as jnp

INF = jnp.inf
NEWTON_STEPS_CRIT = 6  # critical points only split the interval: modest precision suffices
NEWTON_STEPS_ROOT = 12  # the contact time itself: to float64 precision
STEP_TOL = 1e-13  # s (relative beyond 1 s): a Newton step this small has converged


def quadratic_first_crossing(d0, dv, da, horizon, t_min):
    """First ``t`` in ``(t_min, horizon]`` where ``d0 + dv t + ½ da t²`` falls through zero.

    Falling: the derivative ``dv + da t`` is negative there (approaching the line). ``inf`` if none.
    """
    a = 0.5 * da
    b = dv
    c = d0
    disc = b * b - 4.0 * a * c
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    # Numerically stable pair of roots (no cancellation).
    q = -0.5 * (b + jnp.where(b >= 0, sq, -sq))
    small_a = jnp.abs(a) * jnp.maximum(horizon, 1.0) < 1e-14 * (jnp.abs(b) + 1e-300)
    r1 = jnp.where(q != 0, c / jnp.where(q != 0, q, 1.0), INF)
    r2 = jnp.where(a != 0, q / jnp.where(a != 0, a, 1.0), INF)
    lin = jnp.where(b != 0, -c / jnp.where(b != 0, b, 1.0), INF)
    r1 = jnp.where(small_a, lin, r1)
    r2 = jnp.where(small_a, INF, r2)
    real = (disc >= 0) | small_a

    def ok(r):
        falling = (dv + da * r) < 0
        return real & (r > t_min) & (r <= horizon) & falling

    lo = jnp.minimum(r1, r2)
    hi = jnp.maximum(r1, r2)
    return jnp.where(ok(lo), lo, jnp.where(ok(hi), hi, INF))


def _poly4(c, t):
    c4, c3, c2, c1, c0 = c
    return (((c4 * t + c3) * t + c2) * t + c1) * t + c0


def _dpoly4(c, t):
    c4, c3, c2, c1, _ = c
    return ((4.0 * c4 * t + 3.0 * c3) * t + 2.0 * c2) * t + c1


def _ddpoly4(c, t):
    c4, c3, c2, _, _ = c
    return (12.0 * c4 * t + 6.0 * c3) * t + 2.0 * c2


def _bracketed_newton(fn, dfn, lo, hi, steps):
    """Root of a monotone ``fn`` on ``[lo, hi]`` with ``fn(lo)``, ``fn(hi)`` of opposite sign.

    Newton steps, falling back to bisection when a step leaves the bracket. Returns
    ``(lo, hi, x)``: the bracket, oriented as given, and the last iterate.
    """
    f_lo = fn(lo)
    sign_lo = jnp.sign(f_lo)
    x = 0.5 * (lo + hi)

    # Unrolled: XLA fuses all steps into one element-wise loop, with no arrays in between.
    for _ in range(steps):
        fx = fn(x)
        same = jnp.sign(fx) == sign_lo
        lo = jnp.where(same, x, lo)
        hi = jnp.where(same, hi, x)
        d = dfn(x)
        xn = x - fx / jnp.where(d != 0, d, 1.0)
        inside = (d != 0) & (xn > jnp.minimum(lo, hi)) & (xn < jnp.maximum(lo, hi))
        # Converged: a step at the level of rounding noise (which may point either way). Bisecting
        # then would throw the root away for the middle of a bracket that one-sided Newton steps
        # never narrowed.
        converged = (d != 0) & (jnp.abs(xn - x) <= STEP_TOL * jnp.maximum(1.0, jnp.abs(x)))
        x = jnp.where(inside | converged, xn, 0.5 * (lo + hi))
    return lo, hi, x


def quartic_first_contact(p0, p1, p2, dist, horizon, touch_tol):
    """First ``t`` in ``[0, horizon]`` where ``|p0 + p1 t + p2 t²|`` falls to ``dist``.

    ``p0, p1, p2``: ``(..., 2)`` relative position, velocity, half acceleration. ``touch_tol``: a
    gap (m) within which two bodies count as touching at ``t = 0``; touching and approaching
    gives 0. Returns ``inf`` when there is no contact in the interval.
    """
    dot = lambda a, b: a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]  # noqa: E731
    c = (
        dot(p2, p2),
        2.0 * dot(p1, p2),
        dot(p1, p1) + 2.0 * dot(p0, p2),
        2.0 * dot(p0, p1),
        dot(p0, p0) - dist * dist,
    )
    h = jnp.where(jnp.isfinite(horizon), horizon, 0.0)
    zero = jnp.zeros_like(h)

    # 1. Roots of f'' (quadratic) split [0, H] into pieces where f' is monotone.
    a2, b2, c2 = 12.0 * c[0], 6.0 * c[1], 2.0 * c[2]
    disc = b2 * b2 - 4.0 * a2 * c2
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    q = -0.5 * (b2 + jnp.where(b2 >= 0, sq, -sq))
    ra = jnp.where(q != 0, c2 / jnp.where(q != 0, q, 1.0), h)
    rb = jnp.where(a2 != 0, q / jnp.where(a2 != 0, a2, 1.0), h)
    ra = jnp.where(disc >= 0, ra, h)
    rb = jnp.where(disc >= 0, rb, h)
    k1 = jnp.clip(jnp.minimum(ra, rb), 0.0, h)
    k2 = jnp.clip(jnp.maximum(ra, rb), 0.0, h)
    knots_d = (zero, k1, k2, h)

    # 2. The root of f' in each monotone piece (or the piece's end): critical points of f.
    fd = lambda t: _dpoly4(c, t)  # noqa: E731
    fdd = lambda t: _ddpoly4(c, t)  # noqa: E731
    crit = []
    for lo, hi in zip(knots_d[:-1], knots_d[1:], strict=True):
        change = (jnp.sign(fd(lo)) * jnp.sign(fd(hi))) < 0
        _, _, x = _bracketed_newton(fd, fdd, lo, hi, NEWTON_STEPS_CRIT)
        crit.append(jnp.where(change, x, hi))
    knots = (zero, crit[0], crit[1], crit[2], h)

    # 3. First piece where f falls from > 0 to <= 0; its root.
    f = lambda t: _poly4(c, t)  # noqa: E731
    fprime = lambda t: _dpoly4(c, t)  # noqa: E731
    vals = [f(k) for k in knots]
    found = jnp.zeros(h.shape, bool)
    lo_sel = zero
    hi_sel = zero
    for i in range(4):
        hit = (~found) & (vals[i] > 0) & (vals[i + 1] <= 0)
        lo_sel = jnp.where(hit, knots[i], lo_sel)
        hi_sel = jnp.where(hit, knots[i + 1], hi_sel)
        found = found | hit
    lo, hi, x = _bracketed_newton(f, fprime, lo_sel, hi_sel, NEWTON_STEPS_ROOT)
    # Accept the last iterate when it is on the contact to 1e-11 m, else the safe side.
    gap_x = f(x) / (2.0 * dist)
    t_hit = jnp.where(jnp.abs(gap_x) < 1e-11, x, lo)

    touching_now = (c[4] <= 2.0 * dist * touch_tol) & (c[3] < 0)
    t_hit = jnp.where(found, t_hit, INF)
    t_hit = jnp.where(touching_now, 0.0, t_hit)
    return jnp.where(jnp.isfinite(horizon) & (horizon > 0) | touching_now, t_hit, INF)
