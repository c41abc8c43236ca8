"""Mechanical constraints of the gantry robot (the seed's rule-set): where the striker goes for a
shot and whether it can go there.

For a shot sent at angle ``θ`` the striker tip is placed behind the cue ball on the shot line, at
the stand-off from the ball's surface: ``tip = cue − (R + standoff) · (cos θ, sin θ)``. A shot is
*feasible* when

- the gantry reaches the tip: ``x_range × y_range`` (``physics.geometry``: ``params.machine``'s,
  or the cushion-nose rectangle);
- the striker footprint fits: the rectangle from the cue ball's surface back through the
  stand-off gap and the striker's low part (``striker_length``, ``striker_width``) keeps
  ``clearance`` from every other ball and stays inside the cushion noses (that part is at
  ball-centre height, below the cushion tops; the carriage above clears balls and rails).

Power is always one of the three calibrated speeds (``params.powers``). Everything here is
vectorised over angles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from physics.geometry import table_geometry
from physics.params import Params


@dataclass(frozen=True)
class Shot:
    """A shot for the µC: striker tip ``(x, y)`` in m, cue-ball direction ``angle`` in
    ``[0, 2π)``, ``power`` 1, 2 or 3."""

    x: float
    y: float
    angle: float
    power: int

    def to_json(self) -> dict:
        return {"x": self.x, "y": self.y, "angle": self.angle, "power": self.power}


def directions(angles: np.ndarray) -> np.ndarray:
    """``(..., N)`` angles → ``(..., N, 2)`` unit vectors."""
    a = np.asarray(angles, float)
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def striker_tip(cue: np.ndarray, angles: np.ndarray, params: Params) -> np.ndarray:
    """Striker-tip positions ``(..., N, 2)`` for shots at ``angles (..., N)`` on the cue ball at
    ``cue (..., 2)``."""
    back = params.ball.radius + params.machine.standoff
    return np.asarray(cue, float)[..., None, :] - back * directions(angles)


def reachable(tips: np.ndarray, params: Params) -> np.ndarray:
    """``(..., N)`` True where the gantry can place the tip."""
    g = table_geometry(params)
    x, y = tips[..., 0], tips[..., 1]
    return (g.x_range[0] <= x) & (x <= g.x_range[1]) & (g.y_range[0] <= y) & (y <= g.y_range[1])


def _footprint_extent(params: Params) -> tuple[float, float, float]:
    """(near, far, half_width) of the footprint, measured behind the cue-ball centre."""
    m, R = params.machine, params.ball.radius
    return R, R + m.standoff + m.striker_length, m.striker_width / 2


def clear_of_balls(balls: np.ndarray, angles: np.ndarray, params: Params) -> np.ndarray:
    """``(..., N)`` True where the footprint keeps ``clearance`` from every other ball.

    balls: ``(..., 16, 2)`` (NaN rows absent); angles: ``(..., N)``.
    """
    balls = np.asarray(balls, float)
    near, far, half = _footprint_extent(params)
    d = directions(angles)[..., :, None, :]  # (..., N, 1, 2)
    rel = (balls[..., 1:, :] - balls[..., :1, :])[..., None, :, :]  # (..., 1, 15, 2)
    behind = -(rel * d).sum(-1)  # (..., N, 15) distance behind the cue along the shot line
    side = np.abs(rel[..., 1] * d[..., 0] - rel[..., 0] * d[..., 1])
    dx = np.maximum(np.maximum(near - behind, behind - far), 0.0)
    dy = np.maximum(side - half, 0.0)
    gap = np.hypot(dx, dy) - params.ball.radius
    gap = np.where(np.isnan(gap), np.inf, gap)
    return (gap > params.machine.clearance).all(axis=-1)


def inside_cushions(cue: np.ndarray, angles: np.ndarray, params: Params) -> np.ndarray:
    """``(..., N)`` True where the footprint's corners stay within the cushion noses."""
    near, far, half = _footprint_extent(params)
    d = directions(angles)
    n = np.stack([-d[..., 1], d[..., 0]], axis=-1)
    c = np.asarray(cue, float)[..., None, :]
    L, W = params.table.length, params.table.width
    eps = 1e-9
    ok = np.ones(d.shape[:-1], bool)
    for s in (near, far):
        for h in (-half, half):
            p = c - s * d + h * n
            ok &= (p[..., 0] >= -eps) & (p[..., 0] <= L + eps)
            ok &= (p[..., 1] >= -eps) & (p[..., 1] <= W + eps)
    return ok


def feasible(balls: np.ndarray, angles: np.ndarray, params: Params) -> np.ndarray:
    """``(..., N)`` True for shots the robot can physically take from table state
    ``balls (..., 16, 2)`` at ``angles (..., N)``."""
    balls = np.asarray(balls, float)
    angles = np.asarray(angles, float)
    if angles.ndim == 0:
        angles = angles[None]
    cue = balls[..., 0, :]
    return (
        reachable(striker_tip(cue, angles, params), params)
        & inside_cushions(cue, angles, params)
        & clear_of_balls(balls, angles, params)
    )


def shot(cue: np.ndarray, angle: float, power: int, params: Params) -> Shot:
    """The µC's shot specification for sending the cue ball at ``angle`` with ``power``."""
    a = float(angle) % (2 * math.pi)
    if a >= 2 * math.pi:  # rounding of a tiny negative angle
        a = 0.0
    tip = striker_tip(np.asarray(cue, float), np.array([a]), params)[0]
    return Shot(float(tip[0]), float(tip[1]), a, int(power))
