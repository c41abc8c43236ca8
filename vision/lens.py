"""Radial lens distortion, estimated from the table's own rails and removed (issue 13).

A phone's wide-angle lens bends straight lines: the rails, which are straight, bow in the photo.
One parameter says how much — the division model (Fitzgibbon 2001), with the centre of distortion
at the middle of the photo::

    p_u = c + (p_d - c) / (1 + k · r_d²),   r_d = |p_d - c| / (half the photo's diagonal)

(``k < 0``: barrel distortion, the common one of wide lenses). :func:`estimate` finds the ``k``
that makes the edge points found along the four rails (``vision.table``'s full-resolution
profiles) most nearly straight, and keeps it only where it explains a real bow: the rails bow by
more than ``MIN_BOW`` of their length and the straightening removes most of it. Four rails of one
rectangle, near the edges of the picture where distortion is strongest, constrain ``k`` well; the
centre of distortion is not estimated (two more unknowns that four rails pin down poorly, and
phone lenses are centred to a few per cent).

Decision: a photo whose rails show a distortion is undistorted (:meth:`Lens.undistort`, the same
size, so the edges of a strong barrel are cropped) and read again; what is reported in pixels
(the outline, the balls) is mapped back into the photo as it came (:meth:`Lens.distort`). Where
the rails are too short or too few to tell, nothing is changed; a fixed camera with a strong lens
is better calibrated once (``vision.table``'s calibration corners, clicked on the photo).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

K_RANGE = (-0.6, 0.3)  # the k searched: strong barrel to mild pincushion
K_STEPS = 61  # grid over K_RANGE, then refined around the best
MIN_BOW = 0.0012  # rail residual (RMS, share of the rail's length) a distortion must explain
MIN_GAIN = 0.5  # ... and the straightening must remove at least this share of the residual
MIN_POINTS = 12  # edge points per rail for it to count
MIN_RAILS = 3  # rails with enough points


@dataclass(frozen=True)
class Lens:
    """The division model ``k`` of a ``width`` × ``height`` photo."""

    k: float
    width: int
    height: int

    @property
    def centre(self) -> np.ndarray:
        return np.array([(self.width - 1) / 2, (self.height - 1) / 2])

    @property
    def scale(self) -> float:
        return 0.5 * math.hypot(self.width, self.height)

    def undistort_points(self, pts) -> np.ndarray:
        """(n, 2) photo pixels → where a distortion-free lens would have put them."""
        return _undistort(np.asarray(pts, float), self.k, self.centre, self.scale)

    def distort(self, pts) -> np.ndarray:
        """(n, 2) undistorted pixels → the photo's pixels (the inverse of the above)."""
        pts = np.asarray(pts, float)
        c, s, k = self.centre, self.scale, self.k
        d = (pts - c) / s
        ru = np.linalg.norm(d, axis=-1)
        rd = _distorted_radius(ru, k)
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.where(ru > 1e-12, rd / ru, 1.0)
        return c + d * f[..., None] * s

    def undistort(self, image: np.ndarray) -> np.ndarray:
        """The photo as a distortion-free lens would have taken it (same size)."""
        import cv2

        h, w = image.shape[:2]
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
        src = self.distort(np.stack([xs, ys], axis=-1).reshape(-1, 2)).reshape(h, w, 2)
        src = src.astype(np.float32)
        return cv2.remap(image, src[..., 0], src[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)


def estimate(rails: list[np.ndarray], width: int, height: int) -> tuple[Lens | None, float]:
    """(the lens, or None where the rails show no distortion worth removing; the rails' bow
    before, RMS share of their length). ``rails``: per rail (n, 2) edge points, photo pixels."""
    rails = [np.asarray(r, float) for r in rails if len(r) >= MIN_POINTS]
    if len(rails) < MIN_RAILS:
        return None, 0.0
    c = np.array([(width - 1) / 2, (height - 1) / 2])
    s = 0.5 * math.hypot(width, height)

    def residual(k: float) -> float:
        total = 0.0
        for pts in rails:
            u = _undistort(pts, k, c, s)
            span = np.ptp(u, axis=0).max()
            for _ in range(2):  # the line, then again without its worst fifth (balls, pockets)
                mean = u.mean(axis=0)
                w, v = np.linalg.eigh((u - mean).T @ (u - mean) / len(u))
                resid = np.abs((u - mean) @ v[:, 0])
                u = u[resid <= np.percentile(resid, 80)]
            total += float(np.mean(resid ** 2)) / max(span, 1e-9) ** 2
        return math.sqrt(total / len(rails))

    before = residual(0.0)
    if before < MIN_BOW:
        return None, before  # straight rails: nothing to estimate
    grid = np.linspace(*K_RANGE, K_STEPS)
    costs = [residual(k) for k in grid]
    i = int(np.argmin(costs))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    for _ in range(30):  # golden-section refinement between the neighbours
        a = hi - (hi - lo) / 1.618
        b = lo + (hi - lo) / 1.618
        if residual(a) < residual(b):
            hi = b
        else:
            lo = a
    k = 0.5 * (lo + hi)
    after = residual(k)
    if after > (1 - MIN_GAIN) * before:
        return None, before
    return Lens(float(k), int(width), int(height)), before


def _undistort(pts: np.ndarray, k: float, c: np.ndarray, s: float) -> np.ndarray:
    d = (pts - c) / s
    r2 = np.sum(d * d, axis=-1, keepdims=True)
    return c + d / (1 + k * r2) * s


def _distorted_radius(ru: np.ndarray, k: float) -> np.ndarray:
    """r_d with r_u = r_d / (1 + k r_d²): the root of k r_u r_d² - r_d + r_u = 0 near r_u."""
    ru = np.asarray(ru, float)
    if abs(k) < 1e-12:
        return ru
    disc = np.maximum(1 - 4 * k * ru * ru, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rd = np.where(ru > 1e-12, (1 - np.sqrt(disc)) / (2 * k * ru), 0.0)
    return rd
