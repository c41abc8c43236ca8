"""Table layouts: the break rack, seeded random tables, free spots and putting balls back.

Every layout is a ``(16, 2)`` table state in m (NaN rows for balls not on the table), the same
format as :mod:`physics.table_state`. The one home of:

- :func:`rack` — the 8-ball triangle (WPA): apex on the foot spot ``(3L/4, W/2)``, opening
  towards the foot rail, the eight in the middle of the third row, a solid and a stripe in the
  back corners, the rest shuffled, neighbours ``RACK_GAP`` apart (a real rack is never perfectly
  tight); the cue ball on the head string ``x = L/4`` within ``CUE_SPREAD · W`` of the long axis.
- :func:`random_layout` — balls at seeded random places, apart from each other, the cushions and
  (optionally) the pockets; a share of them may be placed touching a ball already down.
- :func:`crowded_layout` — balls up to the cushions, many touching (the camera's hard cases).
- :func:`mid_game_layout` — a random 8-ball table of some solids, some stripes and the eight
  (:func:`group_balls`), clear of the pockets.
- :func:`free_spot` — the free point nearest a wanted one; :func:`respot` and
  :func:`respot_cue` — a pocketed ball put back on its spot (the cue ball on the head spot).

Random layouts draw from the caller's ``numpy.random.Generator`` only, so a seed gives one
layout; the order of draws is part of the contract (benchmarks and self-play figures are
reproduced from their seeds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from physics.params import Params

RACK_GAP = 0.0002  # m between neighbouring racked balls
CUE_SPREAD = 0.15  # the break's cue ball lies within this share of the width of the long axis
MARGIN = 0.005  # m: random balls keep this far from the cushions ...
GAP = 0.005  # m: ... and at least this far from each other
TOUCH_GAP = (0.0003, 0.002)  # m: range of the gap of a ball placed touching another
CROWDED_GAP = 0.0002  # m: least gap between the balls of a crowded layout (below TOUCH_GAP)
POCKET_CLEARANCE = 2.5  # ball radii between a mid-game ball and a pocket's aim point
PLACE_TRIES = 2000  # random draws per ball before a crowded layout leaves it off the table
SPOT_STEP = 0.005  # m: ring spacing of the free-spot search
SPOT_REACH = 0.5  # m: how far from the wanted point the free-spot search looks
SPOT_CLEARANCE = 0.001  # m: a free spot is this far from every ball
RACK_MIDDLE, RACK_CORNERS = 4, (10, 14)  # rack spots (apex first): row 3 centre, back corners


def foot_spot(params: Params) -> np.ndarray:
    """The foot spot ``(2,)``, m: where the rack's apex ball sits."""
    return np.array([0.75 * params.table.length, 0.5 * params.table.width])


def head_spot(params: Params) -> np.ndarray:
    """The head spot ``(2,)``, m: where a pocketed cue ball is put back."""
    return np.array([0.25 * params.table.length, 0.5 * params.table.width])


def rack_spots(params: Params, gap: float = RACK_GAP) -> np.ndarray:
    """``(15, 2)`` centres of the triangle's spots, apex first, row by row."""
    d = 2 * params.ball.radius + gap
    apex = foot_spot(params)
    return np.array([apex + [row * d * math.sqrt(3) / 2, (k - row / 2) * d]
                     for row in range(5) for k in range(row + 1)])  # fmt: skip


def rack(params: Params, rng: np.random.Generator | None = None) -> np.ndarray:
    """``(16, 2)`` a racked table (shuffled by ``rng``, default seed 0), the cue ball behind the
    head string."""
    rng = rng if rng is not None else np.random.default_rng(0)
    order = [b for b in range(1, 16) if b != 8]
    rng.shuffle(order)
    solid = next(b for b in order if b < 8)
    stripe = next(b for b in order if b > 8)
    rest = [b for b in order if b not in (solid, stripe)]
    ids = np.zeros(15, int)
    ids[RACK_MIDDLE] = 8
    a, b = (solid, stripe) if rng.random() < 0.5 else (stripe, solid)
    ids[RACK_CORNERS[0]], ids[RACK_CORNERS[1]] = a, b
    ids[[i for i in range(15) if i not in (RACK_MIDDLE, *RACK_CORNERS)]] = rest
    balls = np.full((16, 2), np.nan)
    balls[ids] = rack_spots(params)
    balls[0] = head_spot(params) + [0.0, rng.uniform(-CUE_SPREAD, CUE_SPREAD) * params.table.width]
    return balls


def group_balls(rng: np.random.Generator, solids: int = 5, stripes: int = 5,
                eight: bool = True) -> list[int]:  # fmt: skip
    """Ball ids of a mid-game 8-ball table: the cue ball, ``solids`` random solids, ``stripes``
    random stripes and (``eight``) the eight."""
    ids = [0, *rng.choice(7, solids, replace=False) + 1, *rng.choice(7, stripes, replace=False) + 9]
    return [*ids, 8] if eight else ids


def mid_game_layout(params: Params, rng: np.random.Generator, solids: int = 5, stripes: int = 5,
                    eight: bool = True) -> np.ndarray:  # fmt: skip
    """``(16, 2)`` a seeded mid-game 8-ball table (:func:`group_balls`), every ball
    ``POCKET_CLEARANCE`` radii from the pockets' aim points."""
    ids = group_balls(rng, solids, stripes, eight)
    return random_layout(params, rng, ids, pocket_clearance=POCKET_CLEARANCE * params.ball.radius)


def crowded_layout(params: Params, rng: np.random.Generator, count: int,
                   touching: float = 0.3) -> np.ndarray:  # fmt: skip
    """``(16, 2)`` ``count`` balls (the cue ball among them) anywhere on the cloth up to the
    cushions, clear of the pockets, a share ``touching`` of them against a ball already down:
    the hard tables of the camera's tests and benchmark."""
    return random_layout(params, rng, count, touching=touching, margin=0.0, gap=CROWDED_GAP,
                         pocket_clearance=POCKET_CLEARANCE * params.ball.radius)  # fmt: skip


def random_layout(
    params: Params,
    rng: np.random.Generator,
    balls: int | Sequence[int] = 16,
    *,
    touching: float = 0.0,
    margin: float = MARGIN,
    gap: float = GAP,
    pocket_clearance: float | None = None,
) -> np.ndarray:
    """``(16, 2)`` a seeded random table.

    balls: the ids to place, in order (e.g. :func:`group_balls`); or a count ``n``: the cue ball
    and ``n - 1`` random object balls, the ids drawn after the places. Each ball is at least
    ``margin`` from the cushions and more than ``gap`` from every ball placed before; with
    ``pocket_clearance`` (m) it is out of every pocket's mouth and that far from every pocket's
    aim point. A share ``touching`` of the balls is placed against one already down (a gap in
    ``TOUCH_GAP``; pass a ``gap`` below it). A ball that finds no place in ``PLACE_TRIES`` draws is
    left off the table.
    """
    n = balls if isinstance(balls, int) else len(balls)
    if not 1 <= n <= 16:
        raise ValueError(f"a layout holds 1 to 16 balls, not {n}")
    spots = _scatter(n, params, rng, touching, margin, gap, pocket_clearance)
    if isinstance(balls, int):
        ids = np.concatenate([[0], rng.permutation(np.arange(1, 16))[: n - 1]]).astype(int)
    else:
        ids = np.asarray(balls, int)
    out = np.full((16, 2), np.nan)
    out[ids] = spots
    return out


def _scatter(n, params: Params, rng, touching, margin, gap, pocket_clearance) -> np.ndarray:
    """``(n, 2)`` places drawn one after the other (NaN for a ball that found none)."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    lo, hi = np.array([R + margin] * 2), np.array([L - R - margin, W - R - margin])
    placed: list[np.ndarray] = []
    out = np.full((n, 2), np.nan)
    for k in range(n):
        for _ in range(PLACE_TRIES):
            if touching and placed and rng.random() < touching:
                other = placed[rng.integers(len(placed))]
                a = rng.uniform(0, 2 * math.pi)
                q = other + (2 * R + rng.uniform(*TOUCH_GAP)) * np.array([math.cos(a), math.sin(a)])
                if not ((lo <= q) & (q <= hi)).all():
                    continue
            else:
                q = rng.uniform(lo, hi)
            if pocket_clearance is not None and _near_pocket(q, pocket_clearance, params):
                continue
            if all(np.hypot(*(q - p)) > 2 * R + gap for p in placed):
                placed.append(q)
                out[k] = q
                break
    return out


def _near_pocket(q: np.ndarray, clearance: float, params: Params) -> bool:
    from physics import position, table_state

    if table_state.in_pocket(q[0], q[1], params) >= 0:
        return True
    aims = position.pocket_aims(params)[0]
    return bool((np.linalg.norm(aims - q, axis=1) < clearance).any())


def free_spot(balls: np.ndarray, near: np.ndarray, params: Params) -> np.ndarray:
    """``(2,)`` the free point nearest ``near`` (rings ``SPOT_STEP`` apart) where a ball fits,
    ``1.5 R`` inside the cushions and ``SPOT_CLEARANCE`` from every ball on ``balls``."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    others = balls[~np.isnan(balls[:, 0])]
    for r in np.arange(0.0, SPOT_REACH, SPOT_STEP):
        count = max(1, int(2 * math.pi * r / SPOT_STEP))
        for a in np.linspace(0, 2 * math.pi, count, endpoint=False):
            p = np.asarray(near) + r * np.array([math.cos(a), math.sin(a)])
            inside = 1.5 * R <= p[0] <= L - 1.5 * R and 1.5 * R <= p[1] <= W - 1.5 * R
            if inside and (len(others) == 0 or
                           np.linalg.norm(others - p, axis=1).min() > 2 * R + SPOT_CLEARANCE):
                return p
    raise RuntimeError(f"no free spot within {SPOT_REACH} m of {tuple(np.round(near, 3))}")


def cue_free_spot(balls: np.ndarray, near: np.ndarray, params: Params) -> np.ndarray:
    """:func:`free_spot` for the cue ball: the free point nearest ``near`` among the other balls
    (the cue ball, wherever it lies, is the one being placed, never in the way)."""
    others = np.array(balls, float)
    others[0] = np.nan
    return free_spot(others, near, params)


def respot(balls: np.ndarray, ball: int, near: np.ndarray, params: Params) -> np.ndarray:
    """``balls`` with ``ball``, when pocketed, put back at the free point nearest ``near``."""
    balls = balls.copy()
    if np.isnan(balls[ball, 0]):
        balls[ball] = free_spot(balls, near, params)
    return balls


def respot_cue(balls: np.ndarray, params: Params) -> np.ndarray:
    """``balls`` with a pocketed cue ball put back on the head spot (the nearest free point)."""
    return respot(balls, 0, head_spot(params), params)
