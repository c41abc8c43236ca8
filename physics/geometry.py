"""The one table geometry: every line, point and region of the table derived from ``Params``.

Frame and numbering (DESIGN.md): origin at the corner of the cushion noses of rails ``x = 0``
and ``y = 0``, ``x`` along the length ``L``, ``y`` along the width ``W``. Pockets counter-clockwise
from the origin: 0 ``(0, 0)``, 1 ``(L/2, 0)``, 2 ``(L, 0)``, 3 ``(L, W)``, 4 ``(L/2, W)``,
5 ``(0, W)``. A pocket *mouth* is the gap it cuts in the cushions:

- a corner mouth ``w_c`` wide is the opening of the 45° line across the corner; it removes
  ``c = w_c / √2`` of cushion from each of the two rails meeting there (``corner_cut``);
- a side mouth ``w_s`` wide removes ``w_s`` of the long rail, centred on ``L/2`` (half-width
  ``side_half``).

A mouth width of 0 means no pocket there. The mouth ends are the *jaw points* (``jaws``): where a
rail's nose line meets the line of the pocket's *facing*. A facing runs from its jaw point into
the pocket, turned ``facing_angle`` from the pocket's axis towards it (the throat narrows behind
the mouth); the rail turns into it round a *nose* of radius ``jaw_radius``, a circle tangent to
both (``jaw_centres``: a point jaw when the radius is 0). The *mouth line* joins the jaw points
(the 45° cut of a corner; the rail line of a side pocket), and a ball is gone once its centre
crosses the pocket's *drop line*, ``depth`` behind the mouth line (the throat). A ball centre
meets a cushion on its *cushion line*, ``R`` inside the nose; a facing on the line ``R`` inside
it, while the contact point lies on the facing (``facing_span``); a nose at ``R + jaw_radius``
from its centre. A ball may rest in the mouth, in front of the drop line, touching nothing
(``in_mouth``). The *aim point* of a pocket is the middle of its mouth.

With facing angles, jaw radii and depths of 0 the pocket is the seed's: point jaws, gone on the
mouth line.

The gantry reaches the whole cushion-nose rectangle unless ``params.machine`` says otherwise
(``x_range``, ``y_range``, ``park_positions`` of ``None`` are derived here).

Used by the simulator's constants (``physics.sim.state.make_consts``), the table-state checks,
position play, the robot's reach, the synthetic camera, the pooltool bridge and the dashboard
(``describe``).
"""

from __future__ import annotations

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
    # Rail length removed at a corner / half of the gap at a side, the rounded noses included:
    # a centre on a cushion line beyond it meets no rail (0: no pocket).
    corner_gap: float
    side_gap: float
    pockets: np.ndarray  # (6, 2) pocket centres on the cushion-nose rectangle
    pocket_present: np.ndarray  # (6,) bool
    mouths: np.ndarray  # (6,) mouth width of each pocket
    jaws: np.ndarray  # (12, 2) jaw points (mouth ends): jaw 2 p + j of pocket p
    jaw_centres: np.ndarray  # (12, 2) centres of the rounded noses (the jaw points if radius 0)
    jaw_radii: np.ndarray  # (12,) nose radius of each jaw
    facing_dir: np.ndarray  # (12, 2) unit direction of each facing, from its jaw point inwards
    facing_n: np.ndarray  # (12, 2) unit normal of each facing, into the pocket's channel
    facing_o: np.ndarray  # (12,) a centre touches facing q where facing_n·r - facing_o = 0
    # (12, 2) the contact's extent along facing q: facing_dir·(r - jaw point) in [lo, hi] (from
    # the nose's tangent point to R past the drop line, so its end is never met first)
    facing_span: np.ndarray
    facings: np.ndarray  # (12, 2, 2) the facing's cushion face, nose tangent point to end
    depths: np.ndarray  # (6,) drop line behind the mouth line of each pocket
    line_n: np.ndarray  # (4, 2) inward normals of the cushion lines y=R, x=L-R, y=W-R, x=R
    line_o: np.ndarray  # (4,) offsets: a centre is on the cloth side where n·r - o >= 0
    drop_n: np.ndarray  # (6, 2) normals of the drop lines, towards the table
    drop_o: np.ndarray  # (6,) offsets: the centre has dropped where n·r - o < 0
    aims: np.ndarray  # (6, 2) aim points (middle of each mouth)
    aim_normals: np.ndarray  # (6, 2) unit normals out of the table into each pocket
    x_range: tuple[float, float]  # reachable striker-tip x, m
    y_range: tuple[float, float]  # reachable striker-tip y, m
    park_positions: tuple[tuple[float, float], ...]  # the machine's two "move" set points

    def _frame(self, x: float, y: float):
        """Depth behind each mouth line (along the pocket's axis, out of the table) and lateral
        offset from its axis of centre (x, y): two (6,) arrays."""
        d = np.array([x, y]) - self.aims
        n = self.aim_normals
        return np.sum(d * n, 1), d[:, 0] * n[:, 1] - d[:, 1] * n[:, 0]

    def in_pocket(self, x: float, y: float) -> int:
        """Pocket number whose throat holds centre (x, y) beyond its drop line, else -1."""
        depth, lateral = self._frame(x, y)
        gone = self.pocket_present & (depth > self.depths) & (np.abs(lateral) < self.mouths / 2)
        return int(np.argmax(gone)) if gone.any() else -1

    def in_mouth(self, x: float, y: float, tol: float = EDGE_TOLERANCE) -> bool:
        """Whether centre (x, y) rests in a pocket's mouth: between its jaws, in front of its drop
        line, touching neither nose nor facing (to ``tol``)."""
        if self.in_pocket(x, y) >= 0:
            return False
        r = np.array([x, y])
        depth, lateral = self._frame(x, y)
        R = self.radius
        p = int(np.argmin(np.linalg.norm(self.pockets - r, axis=1)))  # as the simulator does
        if not self.pocket_present[p] or depth[p] > self.depths[p]:
            return False
        if abs(lateral[p]) > self.mouths[p] / 2 or depth[p] < -2 * R:
            return False
        q = np.array([2 * p, 2 * p + 1])
        gap = np.linalg.norm(r - self.jaw_centres[q], axis=1) - (R + self.jaw_radii[q])
        along = np.sum((r - self.jaws[q]) * self.facing_dir[q], 1)
        on_face = (along >= self.facing_span[q, 0]) & (along <= self.facing_span[q, 1])
        face_gap = np.sum(r * self.facing_n[q], 1) - self.facing_o[q]
        return bool((gap >= -tol).all() and (~on_face | (face_gap >= -tol)).all())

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
            "jaw_centres": self.jaw_centres.tolist(),
            "jaw_radii": self.jaw_radii.tolist(),
            "facings": self.facings.tolist(),
            "depths": self.depths.tolist(),
            "aims": self.aims.tolist(),
            "x_range": list(self.x_range),
            "y_range": list(self.y_range),
            "park_positions": [list(p) for p in self.park_positions],
        }


def _frozen(x, dtype=float) -> np.ndarray:
    a = np.array(x, dtype)
    a.setflags(write=False)
    return a


def _pocket_sides(table, R, jaws, aims, out, rail_n, present):
    """The facings and rounded noses of the 12 jaws (module docstring): arrays of the Geometry
    fields ``jaw_centres, jaw_radii, facing_dir, facing_n, facing_o, facing_span, facings`` and
    the rail length each nose takes off (12,)."""
    pocket = np.repeat(np.arange(6), 2)
    corner = np.isin(pocket, CORNERS)
    angle = np.radians(np.where(corner, table.corner_facing_angle, table.side_facing_angle))
    radius = np.where(corner, table.corner_jaw_radius, table.side_jaw_radius)
    depth = np.where(corner, table.corner_depth, table.side_depth)
    u = out[pocket]  # the pocket's axis, out of the table
    w = np.stack([u[:, 1], -u[:, 0]], 1)
    side = np.sign(np.sum((jaws - aims[pocket]) * w, 1))  # which side of the axis the jaw is on
    inward = -side[:, None] * w  # across the throat, towards the axis
    f = np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * inward
    n = -np.sin(angle)[:, None] * u + np.cos(angle)[:, None] * inward  # f turned to the axis
    # Along the rail, away from the mouth: the nose lies in the wedge between it and f.
    t = np.stack([-rail_n[:, 1], rail_n[:, 0]], 1)
    t = t * np.sign(np.sum((jaws - aims[pocket]) * t, 1))[:, None]
    wedge = np.arccos(np.clip(np.sum(t * f, 1), -1.0, 1.0))
    tangent = radius / np.tan(wedge / 2)  # jaw point to each tangent point of the nose
    centres = jaws + tangent[:, None] * t - radius[:, None] * rail_n
    offset = np.sum(n * jaws, 1) + R
    # The contact's far end: R past the drop line (a centre touching a facing is at most
    # R·sin(angle) shallower than the contact point).
    far = (depth + 2 * R) / np.cos(angle)
    span = np.stack([tangent, far], 1)
    faces = np.stack([jaws + tangent[:, None] * f, jaws + far[:, None] * f], 1)
    on = present[pocket]
    span = np.where(on[:, None], span, [0.0, -1.0])  # an absent pocket's facings are never met
    return centres, radius, f, n, offset, span, faces, np.where(on, tangent, 0.0)


@lru_cache(maxsize=16)
def _derive(table, ball, machine) -> Geometry:
    L, W, R = table.length, table.width, ball.radius
    c = table.corner_mouth / np.sqrt(2.0)
    h = table.side_mouth / 2.0
    s2 = 1.0 / np.sqrt(2.0)
    corner, side = table.corner_mouth > 0, table.side_mouth > 0
    present = np.array([corner, side, corner, corner, side, corner])
    jaws = np.array([
        [c, 0], [0, c],
        [L / 2 - h, 0], [L / 2 + h, 0],
        [L - c, 0], [L, c],
        [L, W - c], [L - c, W],
        [L / 2 + h, W], [L / 2 - h, W],
        [c, W], [0, W - c],
    ])  # fmt: skip
    # The inward normal of the rail each jaw point lies on.
    rail_n = np.array([[0, 1], [1, 0], [0, 1], [0, 1], [0, 1], [-1, 0],
                       [-1, 0], [0, -1], [0, -1], [0, -1], [0, -1], [1, 0]], float)  # fmt: skip
    aims = np.array([[c / 2, c / 2], [L / 2, 0], [L - c / 2, c / 2], [L - c / 2, W - c / 2],
                     [L / 2, W], [c / 2, W - c / 2]])  # fmt: skip
    out = np.array([[-s2, -s2], [0, -1], [s2, -s2], [s2, s2], [0, 1], [-s2, s2]])
    depths = np.array([table.corner_depth, table.side_depth, table.corner_depth] * 2)
    centres, radius, f, n, offset, span, faces, nose = _pocket_sides(
        table, R, jaws, aims, out, rail_n, present
    )
    drop_n = -out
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
        corner_gap=float(c + nose[0]) if corner else 0.0,
        side_gap=float(h + nose[2]) if side else 0.0,
        pockets=_frozen([[0, 0], [L / 2, 0], [L, 0], [L, W], [L / 2, W], [0, W]]),
        pocket_present=_frozen(present, bool),
        mouths=_frozen([table.corner_mouth, table.side_mouth, table.corner_mouth] * 2),
        jaws=_frozen(jaws), jaw_centres=_frozen(centres), jaw_radii=_frozen(radius),
        facing_dir=_frozen(f), facing_n=_frozen(n), facing_o=_frozen(offset),
        facing_span=_frozen(span), facings=_frozen(faces), depths=_frozen(depths),
        line_n=_frozen([[0, 1], [-1, 0], [0, -1], [1, 0]]),
        line_o=_frozen([R, -(L - R), -(W - R), R]),
        drop_n=_frozen(drop_n),
        drop_o=_frozen(np.sum(drop_n * aims, 1) - depths),
        aims=_frozen(aims),
        aim_normals=_frozen(out),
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
