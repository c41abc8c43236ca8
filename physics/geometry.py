"""The one table geometry: every line, point and region of the table derived from ``Params``.

Frame and numbering (DESIGN.md): origin at the corner of the cushion noses of rails ``x = 0``
and ``y = 0``, ``x`` along the length ``L``, ``y`` along the width ``W``. Pockets counter-clockwise
from the origin: 0 ``(0, 0)``, 1 ``(L/2, 0)``, 2 ``(L, 0)``, 3 ``(L, W)``, 4 ``(L/2, W)``,
5 ``(0, W)``. A pocket *mouth* is the gap it cuts in the cushions:

- a corner mouth ``w_c`` wide is the opening of the 45° line across the corner; it removes
  ``c = w_c / √2`` of cushion from each of the two rails meeting there (``corner_cut``);
- a side mouth ``w_s`` wide removes ``w_s`` of the long rail, centred on ``L/2`` (half-width
  ``side_half``).

A mouth width of 0 means no pocket there. The mouth ends are the *jaws* (point cushions); a
ball is gone once its centre crosses the pocket's *drop line* (the line between the jaws of a
corner; the rail line of a side pocket). A ball centre meets a cushion on its *cushion line*,
``R`` inside the nose. The *aim point* of a pocket is the middle of its mouth.

The gantry reaches the whole cushion-nose rectangle unless ``params.machine`` says otherwise
(``x_range``, ``y_range``, ``park_positions`` of ``None`` are derived here).

Used by the simulator's constants (``physics.sim.state.make_consts``), the table-state checks,
position play, the robot's reach, the synthetic camera, the pooltool bridge and the dashboard
(``describe``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from physics.params import Params

CORNERS = (0, 2, 3, 5)
EDGE_TOLERANCE = 0.001  # m: a detected centre may sit this far past a cushion line / jaw


@dataclass(frozen=True, eq=False)
class Geometry:
    """The table of one ``Params`` (arrays are read-only numpy, metres)."""

    length: float  # L
    width: float  # W
    radius: float  # R, ball radius
    corner_mouth: float  # w_c
    side_mouth: float  # w_s
    corner_cut: float  # c = w_c / √2: rail length removed at a corner pocket (0: none)
    side_half: float  # w_s / 2: half-width of a side mouth (0: none)
    pockets: np.ndarray  # (6, 2) pocket centres on the cushion-nose rectangle
    pocket_present: np.ndarray  # (6,) bool
    mouths: np.ndarray  # (6,) mouth width of each pocket
    jaws: np.ndarray  # (12, 2) mouth ends: jaw 2 p + j of pocket p
    line_n: np.ndarray  # (4, 2) inward normals of the cushion lines y=R, x=L-R, y=W-R, x=R
    line_o: np.ndarray  # (4,) offsets: a centre is on the cloth side where n·r - o >= 0
    drop_n: np.ndarray  # (6, 2) normals of the drop lines, towards the table
    drop_o: np.ndarray  # (6,) offsets: the centre has dropped where n·r - o < 0
    aims: np.ndarray  # (6, 2) aim points (middle of each mouth)
    aim_normals: np.ndarray  # (6, 2) unit normals out of the table into each pocket
    x_range: tuple[float, float]  # reachable striker-tip x, m
    y_range: tuple[float, float]  # reachable striker-tip y, m
    park_positions: tuple[tuple[float, float], ...]  # the machine's two "move" set points

    def in_pocket(self, x: float, y: float) -> int:
        """Pocket number whose mouth region holds centre (x, y) beyond its drop line, else -1."""
        c = self.corner_cut
        if self.corner_mouth > 0:
            for p in CORNERS:
                px, py = self.pockets[p]
                if abs(x - px) + abs(y - py) < c:
                    return p
        if self.side_mouth > 0:
            if abs(x - self.length / 2) < self.side_half and (y < 0 or y > self.width):
                return 1 if y < 0 else 4
        return -1

    def in_mouth(self, x: float, y: float, tol: float = EDGE_TOLERANCE) -> bool:
        """Whether centre (x, y) hangs in a pocket's mouth: between the jaws (touching neither,
        to ``tol``), in front of the drop line."""
        if self.in_pocket(x, y) >= 0:
            return False
        c, h, R = self.corner_cut, self.side_half, self.radius
        for p in np.flatnonzero(self.pocket_present):
            px, py = self.pockets[p]
            if p in CORNERS:
                channel = abs(x - px) <= c + tol and abs(y - py) <= c + tol
            else:
                channel = abs(x - px) < h and -tol <= y <= self.width + tol
            jaws = self.jaws[2 * p : 2 * p + 2]
            if channel and all(math.hypot(x - jx, y - jy) >= R - tol for jx, jy in jaws):
                return True
        return False

    def on_cloth(self, x: float, y: float, tol: float = EDGE_TOLERANCE) -> bool:
        """Whether a resting centre lies within the cushion lines ``[R, L−R] × [R, W−R]``."""
        R, L, W = self.radius, self.length, self.width
        return R - tol <= x <= L - R + tol and R - tol <= y <= W - R + tol

    def pocket_points(self, corner_offset: float, side_offset: float) -> list[tuple[float, float]]:
        """Centres of the present pockets (in pocket order) moved out of the table: corners by
        ``corner_offset`` along x and y, sides by ``side_offset`` along y (drawn pocket holes)."""
        out = []
        for p in np.flatnonzero(self.pocket_present):
            (px, py), (nx, ny) = self.pockets[p], np.sign(self.aim_normals[p])
            off = corner_offset if p in CORNERS else side_offset
            out.append((float(px + nx * off), float(py + ny * off)))
        return out

    def to_json(self) -> dict:
        """The geometry the dashboard draws (plain JSON numbers and lists)."""
        return {
            "length": self.length,
            "width": self.width,
            "ball_radius": self.radius,
            "corner_mouth": self.corner_mouth,
            "side_mouth": self.side_mouth,
            "corner_cut": self.corner_cut,
            "side_half": self.side_half,
            "pockets": self.pockets.tolist(),
            "pocket_present": self.pocket_present.tolist(),
            "jaws": self.jaws.tolist(),
            "aims": self.aims.tolist(),
            "x_range": list(self.x_range),
            "y_range": list(self.y_range),
            "park_positions": [list(p) for p in self.park_positions],
        }


def _frozen(x, dtype=float) -> np.ndarray:
    a = np.array(x, dtype)
    a.setflags(write=False)
    return a


@lru_cache(maxsize=16)
def _derive(table, ball, machine) -> Geometry:
    L, W, R = table.length, table.width, ball.radius
    c = table.corner_mouth / np.sqrt(2.0)
    h = table.side_mouth / 2.0
    s2 = 1.0 / np.sqrt(2.0)
    corner, side = table.corner_mouth > 0, table.side_mouth > 0
    jaws = [
        [c, 0], [0, c],
        [L / 2 - h, 0], [L / 2 + h, 0],
        [L - c, 0], [L, c],
        [L, W - c], [L - c, W],
        [L / 2 + h, W], [L / 2 - h, W],
        [c, W], [0, W - c],
    ]  # fmt: skip
    aims = [[c / 2, c / 2], [L / 2, 0], [L - c / 2, c / 2], [L - c / 2, W - c / 2], [L / 2, W],
            [c / 2, W - c / 2]]  # fmt: skip
    x_range = (0.0, L) if machine.x_range is None else tuple(machine.x_range)
    y_range = (0.0, W) if machine.y_range is None else tuple(machine.y_range)
    parks = (
        ((0.0, 0.0), (L, W))
        if machine.park_positions is None
        else tuple(tuple(p) for p in machine.park_positions)
    )
    return Geometry(
        length=L, width=W, radius=R, corner_mouth=table.corner_mouth,
        side_mouth=table.side_mouth, corner_cut=float(c), side_half=float(h),
        pockets=_frozen([[0, 0], [L / 2, 0], [L, 0], [L, W], [L / 2, W], [0, W]]),
        pocket_present=_frozen([corner, side, corner, corner, side, corner], bool),
        mouths=_frozen([table.corner_mouth, table.side_mouth, table.corner_mouth] * 2),
        jaws=_frozen(jaws),
        line_n=_frozen([[0, 1], [-1, 0], [0, -1], [1, 0]]),
        line_o=_frozen([R, -(L - R), -(W - R), R]),
        drop_n=_frozen([[s2, s2], [0, 1], [-s2, s2], [-s2, -s2], [0, -1], [s2, -s2]]),
        drop_o=_frozen([c * s2, 0.0, (c - L) * s2, (c - L - W) * s2, -W, (c - W) * s2]),
        aims=_frozen(aims),
        aim_normals=_frozen([[-s2, -s2], [0, -1], [s2, -s2], [s2, s2], [0, 1], [-s2, s2]]),
        x_range=x_range, y_range=y_range, park_positions=parks,
    )  # fmt: skip


def table_geometry(params: Params) -> Geometry:
    """The geometry of ``params`` (cached: the same sections give the same object)."""
    return _derive(params.table, params.ball, params.machine)


def describe(params: Params) -> dict:
    """JSON-able geometry for the dashboard: ``Geometry.to_json`` plus the striker's size."""
    out = table_geometry(params).to_json()
    out["striker_length"] = params.machine.striker_length
    out["striker_width"] = params.machine.striker_width
    return out
