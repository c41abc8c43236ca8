"""Table geometry derived from the parameters: pocket centres and mouths, cushion segments.

Pockets are numbered counter-clockwise from the origin: 0 (0,0), 1 (L/2,0), 2 (L,0), 3 (L,W),
4 (L/2,W), 5 (0,W). A pocket *mouth* is the gap it cuts in the cushions:
- a corner mouth of width ``w_c`` is the opening of the 45° line across the corner; it removes
  ``w_c / sqrt(2)`` of cushion from each of the two rails meeting there;
- a side mouth of width ``w_s`` removes ``w_s`` of the long rail, centred on ``L/2``.
A mouth width of 0 means no pocket there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from physics.params import Params


@dataclass(frozen=True)
class Geometry:
    length: float
    width: float
    pockets: np.ndarray  # (6, 2) pocket centres on the cushion-nose rectangle, m
    pocket_present: np.ndarray  # (6,) bool
    # Rail gaps: along each rail the intervals (in the rail coordinate) that are open mouths.
    corner_cut: float  # length of rail removed at each corner, m
    side_half: float  # half-width of a side mouth, m


def geometry(params: Params) -> Geometry:
    t = params.table
    L, W = t.length, t.width
    pockets = np.array([[0, 0], [L / 2, 0], [L, 0], [L, W], [L / 2, W], [0, W]], float)
    corner, side = t.corner_mouth > 0, t.side_mouth > 0
    present = np.array([corner, side, corner, corner, side, corner], bool)
    return Geometry(L, W, pockets, present, t.corner_mouth / math.sqrt(2), t.side_mouth / 2)
