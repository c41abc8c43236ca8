"""An outline not of the configured table's shape: its sides moved to straight edges nearby.

The cloth's region (:mod:`vision.table`) is grown over pixels of the cloth's colour. Under a
coloured light (a blue or UV lamp over a green cloth) a dark rail can take the cloth's hue and
lightness, and the region runs over it to the rail's outer edge: that side of the outline is a
rail's width too far out, and the table looks longer (or wider) than it is. The same light can
make a cushion unlike the cloth, and the region stops at its nose, a cushion short.

A rail is not cloth even when its colour is: where the cushion's cloth ends and the rail begins
there is a long straight edge (the seam), parallel on the table to the rail's outer edge and to
the opposite side, and a cushion's width inside it another (the cushion's nose). So where the
outline's shape, measured through the camera, is not the configured table's (the aspect
warning's test, :func:`vision.table.aspect_warnings`), each side's straight edges nearby are
the candidates: lines through the vanishing point of that side and the opposite one (parallel on
the table) where the colour steps by the same LAB vector along most of the side (the median
step: a pocket, a diamond or a ball changes it along a few profiles only), at least half a
cushion's width from the side (nearer is the side's own edge), at most a rail's width and a
quarter inside (the region ran over one rail at most) or a cushion and a half outside (it fell
short by a cushion at most). Of the outlines made of such lines, the one of the configured
shape is taken — within ``ASPECT_FIT`` before merely within the warning's tolerance, then with
the most sides on a seam (an edge with another edge a cushion's width inside it), the fewest
sides moved, the least moved — each moved side refitted to its edge at full resolution.

The configured shape is used only to choose among edges the image shows, never to place a side:
where no outline of them has it, the outline stays as found and the aspect warning says so. An
outline within the warning's tolerance is never changed (a table's configured size is an
estimate: whole percents off), and in low views the aspect is not judged at all.
"""

from __future__ import annotations

import itertools
import math

import cv2
import numpy as np

EDGE_PROFILES = 48  # profiles across a side, over its middle (its corners are pockets)
EDGE_SPAN = (0.06, 0.94)  # share of the side's length the profiles cover
EDGE_STEP = 5.0  # LAB units: the median colour step across a side's profiles of a straight edge
EDGE_HALF = 0.0016  # share of the photo's longer side: half the step's baseline (3 px at 1920)
EDGE_BLUR = 0.5  # Gaussian sigma of the photo the steps are taken in, share of that baseline
MIN_MOVE = 0.5  # share of the cushion's width: an edge nearer the side is the side's own edge
MAX_MOVE = 1.25  # share of the rail's width: the farthest a region runs over a rail (inwards)
OUT_MOVE = 1.5  # share of the cushion's width: the farthest a region falls short of the seam
# (outwards: it stopped at the cushion's nose, the cushion lit unlike the cloth)
CANDIDATES = 2  # nearest edges per side and direction that are tried
SEAM_GAP = (0.6, 1.4)  # shares of the cushion's width: a seam has its cushion's nose this far in
ASPECT_FIT = 0.05  # an outline this near the configured aspect is preferred to one only within
# the warning's tolerance: a cushion's width on a long side (the seam against the nose)
REFIT_SHARE = 0.5  # a profile's step along the median step's colour, share of it, to be fitted
REFIT_POINTS = 8  # profiles on the edge, at least, for the refitted line


def measured_aspect(corners: np.ndarray, K: np.ndarray) -> float:
    """The outline's side 0→1 over its side 1→2 (corners (4, 2) px, table order), measured on
    the table's plane made metric through the camera matrix ``K``."""
    unit = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    Hs = cv2.getPerspectiveTransform(unit, np.asarray(corners, np.float32))
    M = np.linalg.inv(K) @ Hs
    return float(np.linalg.norm(M[:, 0]) / np.linalg.norm(M[:, 1]))


def agrees(measured: float, configured: float, tolerance: float) -> bool:
    """Whether an aspect is within ``tolerance`` (a share, either way) of the configured one."""
    return abs(math.log(measured / configured)) <= math.log(1 + tolerance)


def fit_inner_rails(image_bgr: np.ndarray, corners: np.ndarray, K: np.ndarray,
                    configured: float, tolerance: float, across_m: tuple[float, float],
                    cushion_m: float, rail_m: float) -> tuple[np.ndarray, list[int]] | None:
    """(corners (4, 2) px, the sides moved) of the outline with sides moved to straight edges
    beside them that has the ``configured`` aspect (side 0→1 over 1→2) within ``tolerance``
    (the module's docstring says which); None where no such outline is found. ``across_m``:
    the outline's (width, length) in m, the distance across a long and a short side;
    ``cushion_m``, ``rail_m``: the cushions' and rails' widths."""
    corners = np.asarray(corners, float)
    height, width = image_bgr.shape[:2]
    half = max(2.0, EDGE_HALF * max(width, height))
    blurred = cv2.GaussianBlur(image_bgr, (0, 0), EDGE_BLUR * half)
    lab = cv2.cvtColor(blurred, cv2.COLOR_BGR2LAB).astype(np.float32)
    centre = corners.mean(axis=0)
    options: list[list[tuple]] = []  # per side: (share moved, line, a seam) of each option
    for i in range(4):
        side = _Side(corners, i, centre)
        cushion = cushion_m * side.across / across_m[i % 2]  # px, across this side
        lo, hi = MIN_MOVE * cushion, MAX_MOVE * rail_m * side.across / across_m[i % 2]
        out = OUT_MOVE * cushion
        # every edge from the farthest out to a cushion past the farthest in (the noses)
        edges = side.edges(lab, half, -out, hi + SEAM_GAP[1] * cushion)
        offsets = np.array([o for o, _ in edges])

        def seam(o, offsets=offsets, cushion=cushion):
            gap = offsets - o
            return bool(((gap >= SEAM_GAP[0] * cushion) & (gap <= SEAM_GAP[1] * cushion)).any())

        inward = [e for e in edges if lo <= e[0] <= hi][:CANDIDATES]
        outward = [e for e in edges if -out <= e[0] <= -lo][::-1][:CANDIDATES]
        options.append([(0.0, side.line, seam(0.0))] + [
            (abs(o) / side.across, line, seam(o)) for o, line in
            ((o, side.refit(lab, half, o, step)) for o, step in inward + outward)
            if line is not None])
    best = None
    for choice in itertools.product(*[range(len(o)) for o in options]):
        picked = [options[i][choice[i]] for i in range(4)]
        moved = [i for i in range(4) if choice[i]]
        if not moved:
            continue
        quad = np.array([_intersect(picked[i - 1][1], picked[i][1]) for i in range(4)])
        if not np.isfinite(quad).all() or not cv2.isContourConvex(
                np.round(quad).astype(np.int32).reshape(-1, 1, 2)):
            continue
        aspect = measured_aspect(quad, K)
        if not agrees(aspect, configured, tolerance):
            continue
        key = (not agrees(aspect, configured, ASPECT_FIT), sum(not p[2] for p in picked),
               len(moved), sum(p[0] for p in picked))
        if best is None or key < best[0]:
            best = (key, quad, moved)
    return None if best is None else (best[1].astype(float), best[2])


class _Side:
    """Side ``i`` of the outline (corner ``i`` to ``i + 1``): its inward normal, the vanishing
    point it shares with the opposite side, the distance across to that side (px)."""

    def __init__(self, corners: np.ndarray, i: int, centre: np.ndarray):
        a, b = corners[i], corners[(i + 1) % 4]
        self.a, self.length = a, float(np.linalg.norm(b - a))
        self.d = (b - a) / self.length
        n = np.array([-self.d[1], self.d[0]])
        self.n = n if (centre - a) @ n > 0 else -n
        self.line = (a, self.d)
        c, e = corners[(i + 2) % 4], corners[(i + 3) % 4]
        far = np.cross(np.cross([*a, 1.0], [*b, 1.0]), np.cross([*c, 1.0], [*e, 1.0]))
        mid = a + 0.5 * self.length * self.d
        self.mid = mid
        # the vanishing point's place along the side, from its middle (None: parallel)
        self.r_mid = None
        if abs(far[2]) > 1e-12:
            vp = far[:2] / far[2]
            r = float((mid - vp) @ self.d)
            if abs(r) < 1e6 * self.length:
                self.vp, self.r_mid = vp, r
        self.across = float(abs((0.5 * (c + e) - mid) @ self.n))
        t = np.linspace(EDGE_SPAN[0], EDGE_SPAN[1], EDGE_PROFILES) * self.length
        self.points = a + t[:, None] * self.d
        # a line through the vanishing point at offset o (at the middle) is o * ratio inside
        # the side at each profile
        self.ratio = (np.ones(len(t)) if self.r_mid is None else
                      ((self.points - self.vp) @ self.d) / self.r_mid)

    def _steps(self, lab: np.ndarray, half: float, s: np.ndarray) -> np.ndarray:
        """(profiles, len(s), 3) LAB steps across the side at inward offsets ``s`` (profiles,
        k) px: the colour at ``s + half`` minus that at ``s - half``."""
        def at(off):
            p = self.points[:, None, :] + off[..., None] * self.n
            return cv2.remap(lab, p[..., 0].astype(np.float32), p[..., 1].astype(np.float32),
                             cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return at(s + half) - at(s - half)

    def edges(self, lab: np.ndarray, half: float, lo: float, hi: float) -> list[tuple]:
        """(offset px at the middle, median step (3,)) of the straight edges between ``lo`` and
        ``hi`` inside the side (negative: outside), in order of offset."""
        if hi <= lo:
            return []
        offsets = np.arange(lo - 1.0, hi + 1.0 + 1e-9, 1.0)
        steps = np.median(self._steps(lab, half, self.ratio[:, None] * offsets[None]), axis=0)
        size = np.linalg.norm(steps, axis=-1)
        out = []
        reach = int(math.ceil(2 * half))  # one edge's step spans its baseline: the strongest
        for k in range(1, len(offsets) - 1):  # place within it is that edge
            near = size[max(0, k - reach):k + reach + 1]
            if size[k] >= EDGE_STEP and size[k] >= near.max() and size[k] > size[k + 1]:
                out.append((float(offsets[k]), steps[k]))
        return out

    def refit(self, lab: np.ndarray, half: float, offset: float, step: np.ndarray):
        """The line (point, direction) fitted at full resolution to the edge near ``offset``:
        on each profile, the place of the largest step along the median step's colour, sub-pixel;
        profiles whose step there is small (a pocket, a ball) left out. None: too few."""
        u = step / np.linalg.norm(step)
        fine = np.arange(-half, half + 1e-9, 0.5)
        s = self.ratio[:, None] * offset + fine[None]
        along = self._steps(lab, half, s) @ u
        k = np.clip(np.argmax(along, axis=1), 1, len(fine) - 2)
        rows = np.arange(len(k))
        y0, y1, y2 = along[rows, k - 1], along[rows, k], along[rows, k + 1]
        curve = y0 - 2 * y1 + y2
        frac = np.where(curve < 0, 0.5 * (y0 - y2) / np.where(curve < 0, curve, -1.0), 0.0)
        where = s[rows, k] + np.clip(frac, -1, 1) * 0.5
        keep = y1 >= REFIT_SHARE * np.linalg.norm(step)
        if keep.sum() < REFIT_POINTS:
            return None
        pts = (self.points + where[:, None] * self.n)[keep].astype(np.float32)
        for _ in range(3):
            vx, vy, x0, y0_ = cv2.fitLine(pts, cv2.DIST_HUBER, 0, 0.01, 0.01)
            normal = np.array([-vy[0], vx[0]])
            resid = np.abs((pts - [x0[0], y0_[0]]) @ normal)
            inside = resid < max(0.6, 2.5 * float(np.median(resid)))
            if inside.all() or inside.sum() < REFIT_POINTS:
                break
            pts = pts[inside]
        return np.array([x0[0], y0_[0]]), np.array([vx[0], vy[0]])


def _intersect(l1, l2):
    (p1, d1), (p2, d2) = l1, l2
    A = np.column_stack([d1, -d2])
    if abs(np.linalg.det(A)) < 1e-9:
        return np.array([np.nan, np.nan])
    s = np.linalg.solve(A, p2 - p1)
    return p1 + s[0] * d1
