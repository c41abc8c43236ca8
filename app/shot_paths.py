"""A simulated shot's ball paths as JSON, the form of a plan's ``paths``: ``{"dt": s, "balls":
{id: [[x, y], …]}}`` with only the balls that move, sampled every ``dt`` until the table is at
rest, rounded to 0.1 mm. The server gives each runner-up its paths in this form, and the virtual
robot the paths of the shot it really played, for the dashboard's replay."""

from __future__ import annotations

import numpy as np

DECIMALS = 4  # m: 0.1 mm


def moving_paths(path: np.ndarray, rest_time: float, dt: float) -> dict:
    """``path (T, 16, 2)`` (NaN where a ball is off the table) → the JSON paths of the balls
    that move before ``rest_time``."""
    n = min(len(path), int(np.ceil(rest_time / dt)) + 1)
    path = np.asarray(path[:n], float)
    balls = {}
    for b in range(path.shape[1]):
        track = path[:, b]
        seen = track[~np.isnan(track[:, 0])]
        if len(seen) and (len(seen) < n or np.abs(seen - seen[0]).max() > 1e-9):
            balls[str(b)] = np.round(seen, DECIMALS).tolist()
    return {"dt": float(dt), "balls": balls}


def shot_paths(out, i: int = 0) -> dict | None:
    """The paths of shot ``i`` of a simulator result made with ``paths=True`` (else None)."""
    if out.paths is None:
        return None
    return moving_paths(np.asarray(out.paths[i]), float(out.rest_time[i]), float(out.dt))
