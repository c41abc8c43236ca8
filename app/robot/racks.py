"""A fresh 8-ball rack (WPA rules) for the virtual robot and the planner warm-up.

The apex ball sits on the foot spot ``(3L/4, W/2)``, the triangle opens towards the foot rail,
the 8 ball is in the middle of the third row, the two back corners hold one solid and one stripe,
and the other balls are shuffled. Neighbouring balls are ``RACK_GAP`` apart (a real rack is never
perfectly tight). The cue ball is placed behind the head string ``x = L/4``.
"""

from __future__ import annotations

import math

import numpy as np

from physics.params import Params

RACK_GAP = 0.0002  # m between touching balls of the rack
CUE_OFFSET = 0.1  # m, how far from the long axis the cue ball may be placed for the break


def rack(params: Params, rng: np.random.Generator | None = None) -> np.ndarray:
    """``(16, 2)`` ball centres of a racked table, cue ball behind the head string."""
    rng = rng or np.random.default_rng(0)
    L, W, R = params.table.length, params.table.width, params.ball.radius
    d = 2 * R + RACK_GAP
    spots = []  # (row, position in row) → centre, apex first
    for row in range(5):
        for k in range(row + 1):
            spots.append((3 * L / 4 + row * d * math.sqrt(3) / 2, W / 2 + (k - row / 2) * d))
    order = _rack_order(rng)
    balls = np.full((16, 2), np.nan)
    for ball, spot in zip(order, spots, strict=True):
        balls[ball] = spot
    balls[0] = (L / 4, W / 2 + rng.uniform(-CUE_OFFSET, CUE_OFFSET))
    return balls


def _rack_order(rng: np.random.Generator) -> list[int]:
    """Ball ids for the 15 rack spots (apex first, row by row)."""
    solids, stripes = list(range(1, 8)), list(range(9, 16))
    rng.shuffle(solids)
    rng.shuffle(stripes)
    corner_solid_left = rng.random() < 0.5
    left, right = (solids.pop(), stripes.pop()) if corner_solid_left else (
        stripes.pop(), solids.pop())
    rest = solids + stripes
    rng.shuffle(rest)
    order: list[int | None] = [None] * 15
    order[4] = 8  # middle of the third row (spots 3, 4, 5)
    order[10], order[14] = left, right  # the back row's two corners
    it = iter(rest)
    return [b if b is not None else next(it) for b in order]
