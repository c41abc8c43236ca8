"""Noise: how a real shot, a real table state and a real table differ from the model.

The one home of the three kinds of error of ``params.noise`` (1 σ each):

- :func:`executed` — execution noise: the robot's aim off by σ ``noise.angle_deg`` and its
  launch speed by the relative σ ``noise.speed_rel``;
- :func:`perturbed` — observation noise: a table state as it may really be, every ball off by
  σ ``noise.position`` per axis (the table state's error);
- :func:`model_variant` — model error: a table whose frictions and restitutions differ from the
  model by the relative σ ``noise.model_rel``.

Every function draws from the caller's ``numpy.random.Generator`` only, so a seed repeats a plan
or a self-play rack; the order of the draws is part of the contract (aim errors, then speed
errors; ball displacements in one draw).
"""

from __future__ import annotations

import math

import numpy as np

from physics.params import Noise, Params

OVERLAP_PASSES = 16  # rounds in which balls pushed into each other are put back


def executed(
    angles, speeds, noise: Noise, rng: np.random.Generator, *, samples: int | None = None,
    aim_scale: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The shots as the robot plays them: ``angles`` (rad) and ``speeds`` (m/s), arrays of one
    shape (or scalars), each with its aim error (σ ``aim_scale × noise.angle_deg``) and speed
    error (relative σ ``noise.speed_rel``); with ``samples`` each shot is played that many times
    (a last axis of that length). Angles in ``[0, 2π)``, speeds not below 0."""
    angles, speeds = np.asarray(angles, float), np.asarray(speeds, float)
    if samples is not None:
        angles, speeds = angles[..., None], speeds[..., None]
    shape = np.broadcast_shapes(angles.shape, speeds.shape)
    if samples is not None:
        shape = (*shape[:-1], samples)
    aim = angles + math.radians(noise.angle_deg * aim_scale) * rng.standard_normal(shape)
    speed = speeds * (1 + noise.speed_rel * rng.standard_normal(shape))
    return np.mod(aim, 2 * math.pi), np.maximum(speed, 0.0)


def perturbed(balls: np.ndarray, sigma: float, rng: np.random.Generator,
              params: Params) -> np.ndarray:  # fmt: skip
    """``(16, 2)`` a table state as it may really be, given the observed ``balls``: every ball
    displaced by σ ``sigma`` per axis and kept on the cloth; a ball the noise pushed into another
    (closer than ``2R`` and than they were) keeps its observed centre."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    out = balls + sigma * rng.standard_normal(balls.shape)
    out[:, 0] = np.clip(out[:, 0], R, L - R)
    out[:, 1] = np.clip(out[:, 1], R, W - R)
    seen = np.linalg.norm(balls[:, None] - balls[None], axis=-1)
    alone = ~np.eye(len(balls), dtype=bool)
    for _ in range(OVERLAP_PASSES):
        d = np.linalg.norm(out[:, None] - out[None], axis=-1)
        bad = ((d < np.minimum(2 * R, seen) - 1e-12) & alone).any(axis=1)  # NaN rows: False
        if not bad.any():
            break
        out[bad] = balls[bad]
    return out


def model_variant(params: Params, sigma: float, rng: np.random.Generator) -> Params:
    """``params`` with the cloth and cushion constants a real table never matches exactly
    (both frictions, both restitutions) each scaled by ``1 + sigma·N(0, 1)`` (frictions kept
    positive, restitutions in ``[0.1, 0.999]``): one table as it may really be. ``sigma <= 0``
    gives ``params`` itself and draws nothing."""
    if sigma <= 0:
        return params
    ph = params.physics
    z = 1 + sigma * rng.standard_normal(4)
    return params.with_values({"physics": {
        "sliding_friction": max(ph.sliding_friction * z[0], 1e-4),
        "rolling_friction": max(ph.rolling_friction * z[1], 1e-5),
        "restitution_cushion": float(np.clip(ph.restitution_cushion * z[2], 0.1, 0.999)),
        "restitution_ball": float(np.clip(ph.restitution_ball * z[3], 0.1, 0.999)),
    }})  # fmt: skip
