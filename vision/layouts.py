"""Table layouts for tests and benchmarks: the break rack and seeded random mid-game tables."""

from __future__ import annotations

import math

import numpy as np

from physics.params import Params
from physics.table_state import in_pocket

RACK_ORDER = [1, 9, 2, 10, 8, 3, 11, 4, 12, 5, 13, 6, 14, 7, 15]
POCKET_CLEARANCE = 0.03  # m: random balls keep this far from a pocket's mouth region


def rack(params: Params, gap: float = 0.0005) -> np.ndarray:
    """(16, 2) the 8-ball rack at the foot spot, cue ball at the head string."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    balls = np.full((16, 2), np.nan)
    d = 2 * R + gap
    k = 0
    for row in range(5):
        for j in range(row + 1):
            balls[RACK_ORDER[k]] = (0.75 * L + row * d * math.sqrt(3) / 2,
                                    W / 2 + (j - row / 2) * d)
            k += 1
    balls[0] = (0.25 * L, W / 2)
    return balls


def random_layout(params: Params, rng: np.random.Generator, count: int = 16,
                  touching: float = 0.3) -> np.ndarray:
    """(16, 2) ``count`` balls (the cue ball always among them) at random, non-overlapping
    places; a share ``touching`` of them is placed against a ball already down."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    numbers = [0] + list(rng.permutation(np.arange(1, 16))[: count - 1])
    balls = np.full((16, 2), np.nan)
    placed: list[np.ndarray] = []
    for n in numbers:
        for _ in range(2000):
            if placed and rng.random() < touching:
                other = placed[rng.integers(len(placed))]
                a = rng.uniform(0, 2 * math.pi)
                q = other + (2 * R + rng.uniform(0.0003, 0.002)) * np.array([math.cos(a),
                                                                              math.sin(a)])
            else:
                q = rng.uniform([R, R], [L - R, W - R])
            if not (R <= q[0] <= L - R and R <= q[1] <= W - R):
                continue
            if in_pocket(q[0], q[1], params) >= 0 or _near_pocket(q, params):
                continue
            if all(np.linalg.norm(q - o) >= 2 * R + 0.0002 for o in placed):
                balls[n] = q
                placed.append(q)
                break
    return balls


def _near_pocket(q, params: Params) -> bool:
    t = params.table
    L, W = t.length, t.width
    c = t.corner_mouth / math.sqrt(2) + POCKET_CLEARANCE
    for px, py in ((0, 0), (L, 0), (L, W), (0, W)):
        if t.corner_mouth > 0 and abs(q[0] - px) + abs(q[1] - py) < c:
            return True
    return t.side_mouth > 0 and abs(q[0] - L / 2) < t.side_mouth / 2 + POCKET_CLEARANCE and (
        q[1] < params.ball.radius + 0.01 or q[1] > W - params.ball.radius - 0.01
    )
