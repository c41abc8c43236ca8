"""Cheap estimate of how easy the next shot is: the geometric ghost-ball pot chance.

Used for position play (the value of a cue-ball resting position is the best chance of a next
pot from it) and by self-play's baseline player. No simulation: for each (object ball, pocket)

- the object ball is sent at the pocket's *aim point* (the middle of its mouth); the ghost ball
  sits ``2R`` behind it on that line; the cue ball travels straight to the ghost;
- the pot is impossible when the cut angle exceeds ``planner.max_cut_deg``, the ghost is off the
  cloth, another ball lies within ``2R`` of either straight path, or the robot cannot take the
  aim (``physics.robot.feasible``);
- otherwise the chance is ``erf(h / (√2 · d₂ · σ_φ))``: ``h`` the pocket's usable half-opening
  ``0.5 · mouth · cos(approach) − pocket_allowance · R``, ``d₂`` the object ball's distance to
  the aim point and ``σ_φ`` the object ball's direction error. An aim error ``σ_a`` (plus the
  position error ``σ_p`` of both balls) moves the contact point sideways by
  ``e = √((d₁ σ_a)² + 2 σ_p²)``, which turns the object ball by ``e / (2R cos α)`` for a cut
  angle ``α``.

Speed, spin and throw are ignored; the full planner measures them by simulation. How well this
estimate agrees with the full one is printed by ``poolbot bench plan``.
"""

from __future__ import annotations

import math

import numpy as np

from physics import robot
from physics.geometry import table_geometry
from physics.params import Params


def _erf(x: np.ndarray) -> np.ndarray:
    """The error function, element-wise, from the standard library (scipy.special would add
    half a second to every ``poolbot plan``'s start for this one function)."""
    return _ERF(x).astype(float)


_ERF = np.frompyfunc(math.erf, 1, 1)


def pocket_aims(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Aim points ``(6, 2)``, unit normals into the pockets ``(6, 2)``, mouth widths ``(6,)``
    and which pockets exist ``(6,)`` (``physics.geometry``)."""
    g = table_geometry(params)
    return g.aims, g.aim_normals, g.mouths, g.pocket_present


def _blocked(sx, sy, ex, ey, px, py, skip, reach) -> np.ndarray:
    """True where a ball centre ``(px, py)`` (``(n, K)``, NaN absent, ``skip`` ignored) lies
    within ``reach`` of the segment ``(sx, sy) → (ex, ey)`` (each ``(n,)``)."""
    dx, dy = (ex - sx)[:, None], (ey - sy)[:, None]
    rx, ry = px - sx[:, None], py - sy[:, None]
    length2 = np.maximum(dx * dx + dy * dy, 1e-18)
    t = np.clip((rx * dx + ry * dy) / length2, 0.0, 1.0)
    qx, qy = rx - t * dx, ry - t * dy
    near = (qx * qx + qy * qy) < reach * reach  # NaN compares False: absent balls never block
    return (near & ~skip).any(axis=1)


def pot_chances(
    balls: np.ndarray, targets: np.ndarray, params: Params
) -> tuple[np.ndarray, np.ndarray]:
    """Chance of potting each (ball, pocket) with a straight ghost-ball shot, and its aim angle.

    balls: ``(M, 16, 2)`` table states (NaN rows absent); targets: ``(M, 16)`` bool, the balls
    the shooter may pot. Returns ``chance (M, 16, 6)`` (0 where impossible) and
    ``angle (M, 16, 6)``, the cue-ball launch direction in ``[0, 2π)``.
    """
    balls = np.asarray(balls, float)
    targets = np.asarray(targets, bool)
    M = len(balls)
    chance_out = np.zeros((M, 16, 6))
    angle_out = np.zeros((M, 16, 6))
    ids = np.flatnonzero(targets.any(axis=0))
    if M == 0 or len(ids) == 0:
        return chance_out, angle_out
    R = params.ball.radius
    L, W = params.table.length, params.table.width
    aims, normals, mouths, present = pocket_aims(params)
    cue = balls[:, 0]  # (M, 2)
    obj = balls[:, ids][:, :, None, :]  # (M, T, 1, 2)
    to_pocket = aims[None, None] - obj  # (M, T, 6, 2)
    d2 = np.linalg.norm(to_pocket, axis=-1)
    u = to_pocket / np.maximum(d2, 1e-12)[..., None]
    ghost = obj - 2 * R * u
    to_ghost = ghost - cue[:, None, None, :]
    d1 = np.linalg.norm(to_ghost, axis=-1)
    a = to_ghost / np.maximum(d1, 1e-12)[..., None]
    cos_cut = (a * u).sum(-1)
    cos_approach = (u * normals[None, None]).sum(-1)
    angle = np.mod(np.arctan2(a[..., 1], a[..., 0]), 2 * math.pi)

    noise = params.noise
    sigma_a = math.radians(noise.angle_deg)
    lateral = np.sqrt((d1 * sigma_a) ** 2 + 2 * noise.position**2)
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = targets[:, ids, None] & present[None, None, :] & ~np.isnan(cos_cut)
        ok &= cos_cut > math.cos(math.radians(params.planner.max_cut_deg))
        ok &= (ghost[..., 0] >= R) & (ghost[..., 0] <= L - R)
        ok &= (ghost[..., 1] >= R) & (ghost[..., 1] <= W - R)
        sigma_phi = lateral / (2 * R * np.maximum(cos_cut, 1e-6))
        half = 0.5 * mouths[None, None] * np.clip(cos_approach, 0, 1)
        half = half - params.planner.pocket_allowance * R
        chance = _erf(np.maximum(half, 0) / (math.sqrt(2) * np.maximum(d2, 1e-6) * sigma_phi))
    chance = np.where(ok, np.nan_to_num(chance), 0.0)

    # Blocked paths and the striker only where a pot is possible at all (the costly part).
    m, t, k = np.nonzero(chance > 1e-4)
    if len(m):
        px, py = balls[m, :, 0], balls[m, :, 1]  # (n, 16)
        ball = ids[t]
        skip = (np.arange(16)[None] == ball[:, None]) | (np.arange(16)[None] == 0)
        g = ghost[m, t, k]
        free = ~_blocked(cue[m, 0], cue[m, 1], g[:, 0], g[:, 1], px, py, skip, 2 * R)
        o = balls[m, ball]
        free &= ~_blocked(o[:, 0], o[:, 1], aims[k, 0], aims[k, 1], px, py, skip, 2 * R)
        free &= robot.feasible(balls[m], angle[m, t, k][:, None], params)[:, 0]
        chance[m[~free], t[~free], k[~free]] = 0.0
    chance_out[:, ids] = chance
    angle_out[:, ids] = angle
    return chance_out, angle_out


def position_value(balls: np.ndarray, targets: np.ndarray, params: Params) -> np.ndarray:
    """``(M,)`` best chance of a next pot from each table state (0: none, or no cue ball)."""
    if len(balls) == 0:
        return np.zeros(0)
    chance, _ = pot_chances(balls, targets, params)
    return chance.reshape(len(balls), -1).max(axis=1)


def easiest_pot(balls: np.ndarray, targets, params: Params) -> tuple[int, int, float, float]:
    """The straight-in pot with the best chance: ``(ball, pocket, angle, chance)``; ball ``-1``
    when none is possible."""
    mask = np.zeros(16, bool)
    mask[list(targets)] = True
    chance, angle = pot_chances(np.asarray(balls, float)[None], mask[None], params)
    k = int(np.argmax(chance[0]))
    b, p = divmod(k, 6)
    if chance[0, b, p] <= 0:
        return -1, -1, 0.0, 0.0
    return b, p, float(angle[0, b, p]), float(chance[0, b, p])
