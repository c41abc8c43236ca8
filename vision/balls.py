"""Ball detection: circles of the known size, found in the photo and fitted as spheres.

Decision (the issue suggests detecting in a rectified top view): balls are found in the photo
itself, on a working copy of the table region downscaled so the nearest ball is
``WORK_RADIUS`` px. A sphere photographed is a circle; rectified onto the cloth plane it becomes an
ellipse stretched ``1/sin(elevation)`` away from the camera (1.7× at 35°), and touching balls lose
the shading edge between them. In the photo, the expected radius at each place is known from the
camera pose, so:

1. *Candidates*: gradient Hough circles (OpenCV) in the radius range the pose allows, on a
   channel that mixes brightness (the dark rims between touching balls) with the colour distance
   from the cloth (balls as bright as the cloth).
2. *Sphere fit*: for a candidate centre ``S`` (a point of the plane ``z = R``, the height of
   every ball centre), the exact silhouette — the projection of the circle where the camera's
   rays graze the sphere — is predicted; along 64 rays from the projected centre the strongest
   colour edge near the predicted outline is measured at full resolution, and the centre is
   moved (robust least squares, Tukey weights) until prediction and edges agree. Rays blocked by
   a ball in front, a cue or a hand are rejected as outliers. Because the model is the sphere at
   its true height, the parallax (a centre seen ``R cot(elevation)`` too far) is corrected
   exactly, not by a rule of thumb. The seeds are fitted a batch at a time, every fit a row of
   the same arrays (:func:`fit_balls`: one remap, one colour conversion and one batched solve
   per iteration for all of them), then taken in order as one at a time would be.
3. *Acceptance*: a fit needs edges on a share of its outline (``MIN_SUPPORT``) spread around it,
   a closed outline (an edge on most rays, ``CLOSED_OUTLINE``) and an inside unlike the cloth
   around it (``STANDS_OUT``: not bare cloth, a seam) that is not just the cloth darkened (no
   highlight, no paint: a shadow, :func:`_shadow`; at the table's edge, where the cushions'
   shadows and the pockets' holes lie, more paint is needed, :func:`_shadow_chroma`);
   duplicates (fits closer than a radius) keep the better one; a centre inside a pocket's mouth
   is a ball fallen in (or in a net), not on the table; a centre past the cushion line is
   clamped back onto it, from a little way (``OFF_TABLE_MARGIN``) or, for a whole outline away
   from the pockets (a ball against the cushion, :func:`_against_cushion`), from up to a
   radius (``OFF_TABLE_REACH``), with the cloth around it (the cushion's nose beside it
   counted as the cloth in its own shade, :func:`_cloth_around`); past an outline side that is
   the photo's border (no rail: the table goes on past it) from any distance.
4. *Size*: where the pose predicts the balls' size wrongly, the search is run again at the size
   the first balls measure: one factor (a wrong scale), or, where a cut table's tilt is off, a
   :class:`SizeField` over the photo (the pinhole's ``1/Z``, affine over the image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from physics import table_state
from physics.geometry import table_geometry
from physics.params import Params
from vision.camera import Pinhole
from vision.table import TableView

WORK_RADIUS = 13.0  # px, radius of the nearest ball in the working image
RAYS = 64  # edge rays per ball
SEARCH = (0.7, 1.35)  # edge search along a ray, fractions of the predicted radius
STEPS = 28  # samples along each ray
STEP_SAMPLES = 3  # samples either side of an edge whose mean colours must differ (a step)
FIT_ITERATIONS = 8
INLIER_BAND = 0.07  # edge within this share of the radius of the prediction: an inlier
TUKEY_SCHEDULE = (0.9, 0.6, 0.35, 0.21)  # Tukey cut-off per iteration, radii (then the band)
GIVE_UP_SUPPORT = 0.12  # support after the coarse iterations under which a seed is dropped
RESTART_BELOW = 0.8  # support under which a fit is retried from around its result
RESTART_ROUNDS = 3  # ... again around an improved one, at most this many rounds
MIN_SUPPORT = 0.3  # share of rays with an edge where the sphere predicts one
MIN_EDGE = 10.0  # LAB units: weaker edges are noise, where the edge is sampled a few px apart
MIN_EDGE_FLOOR = 4.0  # LAB units: the threshold for a small ball (its edge sampled under a px)
EDGE_WIDTH = 2.0  # px: a photo's edge is this soft; sampled closer, its step is that much less
EDGE_PRIOR = 0.2  # width of the preference for edges near the predicted radius (fraction)
BLOB_COLOUR = 22.0  # LAB distance from the cloth of a blob seed
SEED_SPACING = 0.4  # seeds closer than this (radii) to an earlier seed are dropped
SEED_SKIP = 0.6  # seeds this close (radii) to a fitted ball are not fitted again
OVERLAP_SLACK = 0.002  # m: two fits closer than 2R - this are one ball (the better kept)
HOUGH_VOTES = 11  # accumulator threshold of the candidate search (low: the fit decides)
RESEED_BLOB = 0.3  # unexplained blob: distance-transform peak of at least this (radii) ...
RESEED_MAX = 40  # ... the largest few on the playing surface (a cue, an arm or a rail in view
# makes dozens of ridge peaks larger than a dark ball's blob on dark cloth), each fitted from its
# peak and from RESEED_STARTS points on each ring around it
RESEED_STARTS = 6
RESEED_REACH = (0.4, 0.8)  # R: the rings of starts around the peak
RESEED_SUPPORT = 0.6  # support a second-pass fit needs (its blob had no ball on a first look)
RESEED_GROW = 1.15  # a fitted ball explains the pixels within this share beyond its outline
RESEED_COLOUR = 8.0  # LAB distance from the local cloth colour of an unexplained blob pixel
RESEED_LIGHT = 4.0  # radii: the scale over which the light on the cloth is taken as even
SHADOW_CHROMA = 0.07  # (r, g) chromaticity: an inside this near the cloth's, and nowhere brighter
# than it, is a shadow, not a ball (:func:`_shadow`) ...
SHADOW_LIGHT = 0.25  # ... where it keeps this share of the cloth's light at least
EDGE_CHROMA = 0.15  # ... and, at the table's edge (EDGE_REACH), an inside without a highlight
# must differ by this much from the cloth's chromaticity to be a ball: the cushions' shadows and
# the pockets' holes lie there, each the cloth darkened under another light (0.09-0.10 off the
# cloth's chromaticity on a held-out red cloth). Every labelled ball of the tuned photos within
# EDGE_REACH of a cushion shows a highlight (98th percentile 134-219 LAB L above the cloth); the
# balls without one lie 5.8 R and more inside and differ by 0.15 and more (a dark ball on a tan
# cloth, reds on a light blue one) or are too dark to read (SHADOW_LIGHT)
EDGE_REACH = 3.0  # R: a centre this near a cushion line (or the photo's border side) is at the edge
STANDS_OUT = 14.0  # LAB units: a ball's inside (75th percentile) this far from the cloth, at least
OFF_TABLE_MARGIN = 0.012  # m a fitted centre may lie past the cushion line (clamped back)
CLAMP_CHECK = 0.003  # m: a centre clamped back further must still fit its edges there
OFF_TABLE_REACH = 1.0  # R: a whole outline (support RESTART_BELOW) may lie this far past the
# cushion line, away from the pockets (POCKET_CLEAR), and is clamped back onto it: a ball against
# a cushion seen through a table frame whose cushion line is off (the configured cushion width
# not the table's, a hidden rail placed from the three in view, the outline a pixel or two off)
POCKET_CLEAR = 3.0  # R: ... from a pocket's point (the corner, or the side pocket's middle)
SCALE_RANGE = (0.8, 1.25)  # a ball's size fitted freely: within this factor of where it starts
SIZE_ROUNDS = 2  # rounds of the photo's size measurement (each from the last one's median)
SIZE_LADDER = (0.6, 0.77, 1.3, 1.7)  # sizes tried where the table is cut and the size is unclear
SIZE_OFF = 0.1  # the balls' median free size this far off the prediction: the pose is off ...
SIZE_BALLS = 3  # ... judged on this many balls at least
SIZE_SAMPLE = 8  # ... and on at most this many (the best supported)
SIZE_TRY = 0.05  # the search run this much either side of a measured size too (find_balls)
FIELD_SAMPLE = 16  # balls (the best supported) whose free sizes the size field is fitted to ...
FIELD_BALLS = 5  # ... at least this many
FIELD_SUPPORT = 0.6  # ... each with this support at least (free and as first fitted)
FIELD_TILT = 0.2  # the field's largest / smallest value over those balls: a tilt this large at
# least (a constant size error is the search's size factor already)
FIELD_SPREAD = 0.3  # the balls spread over this share of the table in view at least, across
# its narrowest direction (standard deviations of pixels): a tilt needs a lever (not a rack)
FIELD_RANGE = (0.5, 2.0)  # the field's values are kept within these
FIELD_ROUNDS = 2  # field searches at most (each field refitted to the balls the last one found)
WEAK_SUPPORT = 0.45  # a fit with edges on less of its outline than this, or one whose centre
# was clamped back onto the cushion line (a pocket's hole or net, a jaw, a rail's edge beyond it)
CLOTH_AROUND = 0.7  # ... must have the cloth on this share of a ring around it at least
AROUND = (1.3, 1.5, 1.7)  # radii: the ring (past a ball's soft edge and its contact shadow)
AROUND_COLOUR = 20.0  # LAB distance (lightness half) from the cloth's colour of cloth pixels
AROUND_CUSHION_AB = 12.0  # LAB a, b distance from the cloth's of a ring pixel past the cushion
# line that is the cushion's cloth: its slope and nose take another light, not another hue (the
# shaded nose beside a ball against a cushion: 4-10 on a light blue cloth) ...
AROUND_CUSHION_LIGHT = 0.4  # ... keeping this share of the cloth's LAB lightness at least (a
# pocket's hole, a rail's black edge, a net are darker: not the cushion)
STRIP_SECTOR = 3  # rays either side of an axis (of RAYS): no edge at all in both opposite
# sectors of 2·this + 1 rays (about 40° each) is a strip, not a ball (below)
CLOSED_OUTLINE = 0.55  # share of the rays that find an edge at all (any radius of the search),
# at least: a ball's outline is closed (:func:`_closed`)
MAX_BALLS = 16  # balls a table can hold: more ball-like shapes found, the least ball-like go
SPILL_REACH = 4.0  # R: the window around a fit in which what its inside is part of is measured
SPILL_MAX = 2.0  # ball areas: a fit whose inside is part of a region off the cloth's colour
# reaching this far past its outline (other balls cut out) is part of something larger (a hand,
# an arm: 3.7-5.4 on a person's hand over the table, where its 16 balls reach 1.0 at most)


@dataclass(frozen=True)
class BallFit:
    """One detected ball: ``xy`` (2,) m, ``pixel`` (2,) projected centre, ``radius_px`` (mean
    outline radius), ``outline`` (RAYS, 2) predicted silhouette px, ``support`` (0-1)."""

    xy: np.ndarray
    pixel: np.ndarray
    radius_px: float
    outline: np.ndarray
    support: float
    depth: float
    scale: float = 1.0  # the outline's size against the camera's prediction (fit_ball)
    clamped: bool = False  # its centre was fitted past the cushion line and clamped back onto it


@dataclass(frozen=True, eq=False)
class SizeField:
    """The balls' size in the photo against the camera's prediction, varying over the photo: a
    pose whose tilt is wrong (a table cut by the photo's edge, its hidden rails placed from the
    two or three in view) predicts the near balls too small and the far ones too large, or the
    other way, and no one size factor fits them all.

    The model is the pinhole's own: a ball's radius in the photo is ``f R / Z`` (times a factor
    of the ray's angle, the same for the true and the predicted pose), and over a plane ``1/Z``
    is an affine function of the normalised image coordinates ``(u, v) = (p - c) / f``. So the
    true size against the predicted one is ``Z_pred (α u + β v + γ)``, written here as
    ``c + (Z_pred / z0) (a u + b v)``: ``c`` a size factor (the case of a wrong scale alone),
    ``a, b`` the tilt the pose missed; ``z0`` the predicted depth of the table's centre. With the
    true pose the field is 1 everywhere. Values are kept within ``FIELD_RANGE``."""

    cam: Pinhole
    c: float
    a: float
    b: float
    z0: float

    def at(self, xy: np.ndarray, z: float) -> np.ndarray:
        """The size factor at the table points ``xy`` (B, 2) of the plane at height ``z``."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        S = np.column_stack([xy, np.full(len(xy), z)])
        cam = self.cam
        uv = (cam.project(S) - cam.c) / cam.f
        s = self.c + cam.depth(S) / self.z0 * (self.a * uv[:, 0] + self.b * uv[:, 1])
        return np.clip(s, *FIELD_RANGE)

    def __float__(self) -> float:  # its value at the middle of the photo
        return float(np.clip(self.c, *FIELD_RANGE))


def _spread(pixels: np.ndarray) -> float:
    """The standard deviation of the points ``pixels`` (n, 2) across their narrowest
    direction."""
    if len(pixels) < 3:
        return 0.0
    return float(np.sqrt(max(np.linalg.eigvalsh(np.cov(np.asarray(pixels, float).T))[0], 0.0)))


def _table_in_view(cam: Pinhole, params: Params, n: int = 24) -> np.ndarray:
    """Pixels of a grid over the playing surface (the plane of the ball centres) that lie in
    the photo."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    g = np.array([[x, y, R] for x in np.linspace(0, L, n) for y in np.linspace(0, W, n // 2)])
    g = g[cam.depth(g) > 0]
    px = cam.project(g)
    inside = (px[:, 0] >= 0) & (px[:, 0] < cam.width) & (px[:, 1] >= 0) & (px[:, 1] < cam.height)
    return px[inside]


def _sizes_at(size, xy: np.ndarray, R: float) -> np.ndarray:
    """(B,) the size factor (a number, or a :class:`SizeField`) at the table points ``xy``."""
    n = len(np.asarray(xy).reshape(-1, 2))
    if isinstance(size, SizeField):
        return size.at(xy, R)
    if np.ndim(size):  # one per point
        return np.array(size, float).reshape(n)
    return np.full(n, float(size))


def fit_field(cam: Pinhole, pixels: np.ndarray, scales: np.ndarray, R: float,
              centre: np.ndarray) -> SizeField | None:
    """The :class:`SizeField` that the free sizes ``scales`` (n,) of balls seen at ``pixels``
    (n, 2) follow, by least squares on their logarithms with Tukey weights (a ball fitted to a
    wrong outline, a smaller cue ball, is an outlier); ``centre`` the table's centre (table
    frame, m). None with fewer than ``FIELD_BALLS`` balls or where they do not fix a tilt (all
    on one line)."""
    pixels = np.asarray(pixels, float).reshape(-1, 2)
    scales = np.asarray(scales, float)
    if len(scales) < FIELD_BALLS:
        return None
    H_inv = np.linalg.inv(cam.plane_homography(R))
    xy = _to_plane_many(H_inv, pixels)
    S = np.column_stack([xy, np.full(len(xy), R)])
    z0 = float(cam.depth(np.array([centre[0], centre[1], R])))
    uv = (pixels - cam.c) / cam.f
    zr = cam.depth(S) / z0
    A = np.column_stack([np.ones(len(xy)), zr * uv[:, 0], zr * uv[:, 1]])
    spread = np.linalg.svd(A - A.mean(axis=0), compute_uv=False)
    if spread[1] < 1e-3 * max(spread[0], 1e-12):
        return None  # the balls lie on one line: the tilt across it is unknown
    w = np.ones(len(scales))
    coef = np.array([float(np.median(scales)), 0.0, 0.0])
    for _ in range(6):
        resid = np.log(np.maximum(A @ coef, 1e-3)) - np.log(scales)
        cut = max(0.05, 4.685 * 1.4826 * float(np.median(np.abs(resid))))
        w = np.where(np.abs(resid) < cut, (1 - (resid / cut) ** 2) ** 2, 0.0)
        if (w > 0).sum() < FIELD_BALLS:
            return None
        # linearised: A coef ≈ scale (relative errors): weight each row by 1 / scale
        sw = np.sqrt(w)
        coef = np.linalg.lstsq(A * (sw / scales)[:, None], sw, rcond=None)[0]
    return SizeField(cam, float(coef[0]), float(coef[1]), float(coef[2]), z0)


def silhouette(cam: Pinhole, centre: np.ndarray, R: float, n: int = RAYS) -> np.ndarray:
    """(n, 2) pixels of the outline of the sphere ``centre`` (3,), radius ``R``."""
    return _silhouettes(cam, np.asarray(centre, float)[None], R, n)[0][0]


def _silhouettes(cam: Pinhole, centres: np.ndarray, R: float, n: int = RAYS):
    """The outlines of the spheres ``centres`` (B, 3), radius ``R``: (B, n, 2) pixels ordered by
    image angle around each projected centre, and those centres (B, 2). The outline is the
    projection of the circle of grazing points: centre ``S - axis R²/d``, radius
    ``R sqrt(1 - R²/d²)`` about the viewing axis."""
    v = centres - cam.centre
    d = np.sqrt(np.einsum("bi,bi->b", v, v))
    axis = v / d[:, None]
    ring_c = centres - axis * (R * R / d)[:, None]
    ring_r = R * np.sqrt(np.maximum(1 - R * R / (d * d), 1e-9))
    zero = np.zeros(len(d))
    a = np.column_stack([axis[:, 1], -axis[:, 0], zero])  # axis × z
    flat = np.einsum("bi,bi->b", a, a) < 1e-12
    if flat.any():  # looking straight down the axis: axis × x
        a[flat] = np.column_stack([zero[flat], axis[flat, 2], -axis[flat, 1]])
    a /= np.sqrt(np.einsum("bi,bi->b", a, a))[:, None]
    b = np.cross(axis, a)
    cos, sin = _circle(n)
    pts = ring_c[:, None] + ring_r[:, None, None] * (cos[None, :, None] * a[:, None]
                                                      + sin[None, :, None] * b[:, None])
    out = cam.project(pts)
    p = cam.project(centres)
    order = np.argsort(np.arctan2(out[..., 1] - p[:, None, 1], out[..., 0] - p[:, None, 0]),
                       axis=1)
    return np.take_along_axis(out, order[..., None], axis=1), p


@lru_cache(maxsize=8)
def _circle(n: int) -> tuple[np.ndarray, np.ndarray]:
    ang = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.cos(ang), np.sin(ang)


def find_balls(image_bgr: np.ndarray, view: TableView, params: Params) -> list[BallFit]:
    """Every ball on the cloth, fitted; unordered, not yet identified.

    Where the balls fitted first are another size than the camera predicts (its pose is off: a
    hidden rail placed from the three in view, an outline off by a cushion), the photo's size
    factor is measured on them (:func:`_photo_size`, or the size ladder where the table is cut)
    and the whole search is run again with the predicted outlines that much larger or smaller,
    and ``SIZE_TRY`` either side of it (the search at a wrong size is chaotic: a rack's fits
    fall apart a percent off); of all the searches run, the most complete is kept
    (:func:`_completeness`: a measured size that explains the outlines worse than the
    prediction did was measured on wrong fits). Where the table is cut by the photo's edge (its
    pose rests on the rails in view, its tilt uncertain) and the best search's balls, spread
    over the table, measure sizes that vary over the photo, the search is run again with the
    :class:`SizeField` they follow (:func:`_size_field`), and again with the field refitted to
    what that search found, kept where more complete."""
    searched: dict[float, list[BallFit]] = {}

    def search(size: float) -> list[BallFit]:
        if size not in searched:
            searched[size] = _find_at(image_bgr, view, params, size)
        return searched[size]

    fits = search(1.0)
    size = _photo_size(image_bgr, view.camera, fits, params, MIN_EDGE)
    if size is None and view.cut_sides:
        size = _size_from_ladder(image_bgr, view, params, fits, search)
    if size is not None:
        for s in (size, size * (1 - SIZE_TRY), size * (1 + SIZE_TRY)):
            search(s)
    best = max(searched.values(), key=_completeness)
    for _ in range(FIELD_ROUNDS if view.cut_sides else 0):
        field = _size_field(image_bgr, view.camera, best, params)
        if field is None:
            break
        found = _find_at(image_bgr, view, params, field)
        if _completeness(found) <= _completeness(best):
            break
        best = found
    from vision.cluster import refine_clusters  # a rack's balls, placed together

    return refine_clusters(image_bgr, view, params, best)


def _size_field(image_bgr, cam: Pinhole, fits: list[BallFit],
                params: Params) -> SizeField | None:
    """Where the balls' sizes against the camera's prediction vary over the photo (the pose's
    tilt is off), the :class:`SizeField` they follow, else None: the ``FIELD_SAMPLE`` best
    supported ``fits`` refitted with their size free (each from its own), the field fitted to
    those that fit well (:func:`fit_field`), kept where it varies by ``FIELD_TILT`` at least over
    them."""
    R = params.ball.radius
    best = [f for f in sorted(fits, key=lambda f: -f.support)[:FIELD_SAMPLE]
            if f.support >= FIELD_SUPPORT]
    if len(best) < FIELD_BALLS:
        return None
    free = fit_balls(image_bgr, cam, np.array([f.xy for f in best]), params, MIN_EDGE, True,
                     np.array([f.scale for f in best]))
    free = [f for f in free if f is not None and f.support >= FIELD_SUPPORT]
    if len(free) < FIELD_BALLS:
        return None
    pixels = np.array([f.pixel for f in free])
    if _spread(pixels) < FIELD_SPREAD * _spread(_table_in_view(cam, params)):
        return None
    field = fit_field(cam, pixels, np.array([f.scale for f in free]), R,
                      np.array([params.table.length / 2, params.table.width / 2]))
    if field is None:
        return None
    H_inv = np.linalg.inv(cam.plane_homography(R))
    values = field.at(_to_plane_many(H_inv, pixels), R)
    return field if values.max() >= (1 + FIELD_TILT) * values.min() else None


def _completeness(fits: list[BallFit]) -> float:
    """How completely the fits' outlines are explained by edges: the sum of each fit's support
    to the fourth power (whole outlines count, scattered partial ones little)."""
    return float(sum(f.support**4 for f in fits))


def _size_from_ladder(image_bgr, view: TableView, params: Params,
                      fits: list[BallFit], search) -> float | None:
    """Where the table is cut by the photo's edge (its pose rests on fewer rails) and the balls
    fitted at the predicted size are too wrong to measure theirs (each free fit stays stuck on
    a wrong outline: a number disc, two balls at once), the size of ``SIZE_LADDER`` at which
    the whole search's outlines are the most complete (:func:`_completeness`), refined by the
    free fits of its best balls; None where the prediction is best. ``search(size)``: the
    search at a size (:func:`find_balls`' own, which keeps what it ran)."""
    best = (_completeness(fits), 1.0, fits)
    for size in SIZE_LADDER:
        found = search(size)
        score = _completeness(found)
        if score > best[0]:
            best = (score, size, found)
    if best[1] == 1.0:
        return None
    size = best[1]
    scales = _free_scales(image_bgr, view.camera, best[2], params, MIN_EDGE, size)
    return float(np.median(scales)) if len(scales) >= SIZE_BALLS else size


def _find_at(image_bgr: np.ndarray, view: TableView, params: Params,
             size: float | SizeField) -> list[BallFit]:
    """One search, the camera's predicted outlines times ``size`` (1: as predicted; a
    :class:`SizeField`: a factor varying over the photo); where ``size`` is not 1, the seeds
    that found no ball are fitted again with the size free."""
    cam = view.camera
    R = params.ball.radius
    L, W = params.table.length, params.table.width
    H_centre = cam.plane_homography(R)
    H_inv = np.linalg.inv(H_centre)
    # expected radius over the table
    grid = np.array([[x, y, R] for x in np.linspace(R, L - R, 5) for y in np.linspace(R, W - R, 3)])
    radii = _sizes_at(size, grid[:, :2], R) * cam.f * R / cam.depth(grid)
    r_min, r_max = float(radii.min()), float(radii.max())
    region = view.corners
    x0, y0 = np.floor(region.min(axis=0) - 2 * r_max).astype(int)
    x1, y1 = np.ceil(region.max(axis=0) + 2 * r_max).astype(int)
    h, w = image_bgr.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    crop = image_bgr[y0:y1, x0:x1]
    k = min(1.0, WORK_RADIUS / r_max)
    work = cv2.resize(crop, (max(1, round(crop.shape[1] * k)), max(1, round(crop.shape[0] * k))),
                      interpolation=cv2.INTER_AREA)
    lab, far = _work_colours(work, view.cloth_lab)
    channel = _candidate_channel(lab, far)
    seam = (region - [x0, y0]) * k
    mask = np.zeros(channel.shape, np.uint8)
    cv2.fillPoly(mask, [np.round(seam).astype(np.int32)], 255)
    channel = cv2.bitwise_and(channel, mask)
    circles = cv2.HoughCircles(
        channel, cv2.HOUGH_GRADIENT, dp=1, minDist=max(2.0, 1.3 * r_min * k),
        param1=60, param2=HOUGH_VOTES,
        minRadius=max(2, int(0.8 * r_min * k)), maxRadius=int(math.ceil(1.15 * r_max * k)),
    )
    seeds = [] if circles is None else list(circles[0, :, :2])
    seeds += _blob_seeds(far, mask, r_min * k)
    seeds = _thin(seeds, SEED_SPACING * r_min * k)
    ky, kx = work.shape[0] / crop.shape[0], work.shape[1] / crop.shape[1]
    starts = (np.array(seeds).reshape(-1, 2) + 0.5) / [kx, ky] - 0.5 + [x0, y0]
    min_edge = MIN_EDGE
    fits: list[BallFit] = []
    sides = view.border_sides
    failed = _fit_seeds(image_bgr, cam, H_inv, starts, params, min_edge, size, fits,
                        open_sides=sides)
    if isinstance(size, SizeField) or size != 1.0:
        # the balls are not the size the camera predicts: the seeds that found no ball of the
        # size measured on the others are fitted again with their own size free
        _fit_seeds(image_bgr, cam, H_inv, np.array(failed).reshape(-1, 2), params, min_edge,
                   size, fits, free=True, open_sides=sides)
    # in the plane of the ball centres a ball is 2R·size across: touching balls are that far
    apart = _apart(size, R)
    kept = _dedupe(fits, apart)
    # second pass: blobs no fitted ball explains (a seed that started too far off the centre,
    # e.g. on a stripe's white cap or between touching balls), fitted from several starts
    reseeds = [_to_plane(H_inv, px) for px in _unexplained_seeds(
        lab, far, mask, kept, r_min * k, (kx, ky), (x0, y0))]
    # on the playing surface, or as far past the cushion line as a fit is clamped back from (a
    # ball against a cushion whose centre the frame puts a little past it)
    lo, hi = _open(np.array([R, R]), np.array([L - R, W - R]), sides)
    reseeds = [xy for xy in reseeds if (lo - OFF_TABLE_MARGIN <= xy).all()
               and (xy <= hi + OFF_TABLE_MARGIN).all()]
    beyond = [not ((lo <= xy).all() and (xy <= hi).all()) for xy in reseeds[:RESEED_MAX]]
    for best, past in zip(_best_of_starts(image_bgr, cam, reseeds[:RESEED_MAX], params,
                                          min_edge, size, sides), beyond, strict=True):
        # a blob past the cushion line is a ball against the cushion only with a whole outline
        need = RESTART_BELOW if past else RESEED_SUPPORT
        if best is not None and best.support >= need and all(
                np.linalg.norm(best.xy - g.xy) > apart(best, g) for g in kept):
            kept.append(best)  # a new ball, never one in place of a ball fitted before
    kept = [f for f in kept if table_state.in_pocket(f.xy[0], f.xy[1], params) < 0
            and _stands_out(image_bgr, f)
            and not _shadow(image_bgr, f, _shadow_chroma(f, params, sides))]
    return _with_cloth_around(image_bgr, kept, view.cloth_lab, _past_cushions(cam, params, sides))


def _past_cushions(cam: Pinhole, params: Params, open_sides: tuple = ()):
    """A function telling, for pixels (n, 2), which lie past the cushion lines (on the cushions,
    the rails or beyond: the cloth plane's points off the playing surface), the ``open_sides``
    (the photo's border) not counted."""
    lo, hi = _open(np.zeros(2), np.array([params.table.length, params.table.width]), open_sides)
    H_inv = np.linalg.inv(cam.plane_homography(0.0))

    def past(pixels: np.ndarray) -> np.ndarray:
        xy = _to_plane_many(H_inv, np.asarray(pixels, float).reshape(-1, 2))
        return ~((lo <= xy) & (xy <= hi)).all(axis=1)

    return past


def _with_cloth_around(image_bgr: np.ndarray, fits: list[BallFit],
                       cloth_lab: np.ndarray, past=None) -> list[BallFit]:
    """``fits`` less the weak ones (under ``WEAK_SUPPORT``) and the ones clamped back onto the
    cushion line (fitted past it: a pocket's hole or net, a jaw, a rail's edge) that have not
    the cloth on ``CLOTH_AROUND`` of a ring around them (:func:`_cloth_around`). A ball against
    a cushion has the cloth or the cushion, in the cloth's colour, all round (the cushion's part
    told by ``past``, :func:`_past_cushions`: the cloth's hue under another light)."""
    return [f for f in fits if (f.support >= WEAK_SUPPORT and not f.clamped)
            or _cloth_around(image_bgr, f, fits, cloth_lab, past) >= CLOTH_AROUND]


SEED_BATCH = 32  # seeds fitted at once (a later seed on a ball fitted in the batch is wasted)


def _fit_seeds(image_bgr, cam: Pinhole, H_inv: np.ndarray, starts: np.ndarray, params: Params,
               min_edge: float, size: float, fits: list[BallFit], free: bool = False,
               open_sides: tuple = ()) -> list:
    """Fit the seeds ``starts`` (n, 2 px) in order, each one not on a ball already in ``fits``
    (appended to it): a weak fit (support under ``RESTART_BELOW``) is replaced by the best of
    fits started around it (a wrong local optimum: a shadow, a stripe); with ``free`` (the size
    fitted too) a fit needs ``RESEED_SUPPORT``. Seeds are fitted ``SEED_BATCH`` at a time, then
    taken in order as one at a time would. Returns the seeds that found no ball (px)."""
    failed = []
    todo = list(range(len(starts)))

    def on_a_ball(px):
        return any(np.linalg.norm(px - f.pixel) < SEED_SKIP * f.radius_px for f in fits)

    while todo:
        batch = []
        while todo and len(batch) < SEED_BATCH:
            i = todo.pop(0)
            if not on_a_ball(starts[i]):
                batch.append(i)
        if not batch:
            break
        xy = _to_plane_many(H_inv, starts[batch])
        found = fit_balls(image_bgr, cam, xy, params, min_edge, free, size, open_sides)
        if not free:
            found = _restarts(image_bgr, cam, found, params, min_edge, size, open_sides)
        for i, fit in zip(batch, found, strict=True):
            if on_a_ball(starts[i]):
                continue  # fitted by a seed before it in this batch
            if fit is not None and (not free or fit.support >= RESEED_SUPPORT):
                fits.append(fit)
            else:
                failed.append(starts[i])
    return failed


def _restarts(image_bgr, cam: Pinhole, found: list, params: Params, min_edge: float,
              size: float, open_sides: tuple = ()) -> list:
    """``found`` with each weak fit (support under ``RESTART_BELOW``) replaced by the best of
    six fits started 0.4 R around it, where one is better supported; a fit so improved and
    still weak is restarted around again (the basin it climbed into may hold a better one
    still), ``RESTART_ROUNDS`` rounds at most."""
    found = list(found)
    weak = [i for i, f in enumerate(found) if f is not None and f.support < RESTART_BELOW]
    ring = 0.4 * params.ball.radius * np.column_stack([np.cos(_RESTART_ANGLES),
                                                       np.sin(_RESTART_ANGLES)])
    for _ in range(RESTART_ROUNDS):
        if not weak:
            break
        starts = np.concatenate([found[i].xy + found[i].scale * ring for i in weak])
        others = fit_balls(image_bgr, cam, starts, params, min_edge, scale=size,
                           open_sides=open_sides)
        better = []
        for j, i in enumerate(weak):
            before = found[i]
            for other in others[j * len(ring):(j + 1) * len(ring)]:
                if other is not None and other.support > found[i].support:
                    found[i] = other
            if found[i] is not before and found[i].support < RESTART_BELOW:
                better.append(i)
        weak = better
    return found


_RESTART_ANGLES = np.linspace(0, 2 * math.pi, 6, endpoint=False)


def _best_of_starts(image_bgr, cam: Pinhole, points: list, params: Params, min_edge: float,
                    size: float, open_sides: tuple = ()) -> list:
    """Per table point of ``points`` (an unexplained blob), the fit from it or from the rings
    around it (:func:`_starts_around`), tried in that order: the first with ``RESTART_BELOW``
    support, else the best supported; where none reaches ``RESEED_SUPPORT``, the same with the
    size fitted too (a ball of another size than the rest, an English set's smaller cue ball,
    fits no outline of theirs). None where nothing fits. The starts are fitted a ring at a
    time for every point still without a fit that good."""
    best: list = [None] * len(points)
    for free in (False, True):
        todo = [i for i in range(len(points))
                if best[i] is None or best[i].support < RESEED_SUPPORT]
        R = params.ball.radius
        starts = {i: _starts_around(points[i], R * float(_sizes_at(size, points[i], R)[0]))
                  for i in todo}
        done = 0
        for ring in (1, RESEED_STARTS, RESEED_STARTS):  # the point, then each ring around it
            todo = [i for i in todo if best[i] is None or best[i].support < RESTART_BELOW]
            if not todo:
                break
            found = fit_balls(image_bgr, cam, np.concatenate(
                [starts[i][done:done + ring] for i in todo]), params, min_edge, free, size,
                open_sides)
            for k, i in enumerate(todo):
                for fit in found[k * ring:(k + 1) * ring]:
                    if fit is not None and (best[i] is None or fit.support > best[i].support):
                        best[i] = fit
                    if best[i] is not None and best[i].support >= RESTART_BELOW:
                        break
            done += ring
    return best


def _cloth_around(image_bgr: np.ndarray, fit: BallFit, fits: list[BallFit],
                  cloth_lab: np.ndarray, past=None) -> float:
    """Share of a ring just outside ``fit`` (``AROUND`` radii), less the parts inside the other
    ``fits`` (balls it touches), that is the cloth's colour (within ``AROUND_COLOUR``,
    lightness counted half: shading). A ball partly hidden (a hand, a cue) or against a cushion
    keeps the cloth around the rest of its edge; a weak fit on a hand's knuckles, in a pocket's
    hole or on a cushion beside it has little. Where ``past`` (pixels → past the cushion line,
    :func:`_past_cushions`) is given, the ring's points on the cushion are its cloth where they
    keep the cloth's hue (``AROUND_CUSHION_AB``) and ``AROUND_CUSHION_LIGHT`` of its lightness:
    a ball against a cushion has the cushion's nose beside it, in its own shade."""
    r = fit.radius_px
    ang = np.linspace(0, 2 * math.pi, 48, endpoint=False)
    pts = (fit.pixel + (np.asarray(AROUND)[:, None, None] * r)
           * np.stack([np.cos(ang), np.sin(ang)], -1)).reshape(-1, 2)
    free = np.ones(len(pts), bool)
    for g in fits:
        if g is not fit:
            free &= np.linalg.norm(pts - g.pixel, axis=1) >= 1.1 * g.radius_px
    if not free.any():
        return 1.0  # all round other balls (a rack): nothing to judge by
    maps = pts[free].astype(np.float32).reshape(1, -1, 2)
    prof = cv2.remap(image_bgr, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)
    lab = cv2.cvtColor(prof, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float32)
    d = lab - np.asarray(cloth_lab, np.float32)
    d[:, 0] *= 0.5
    cloth = np.linalg.norm(d, axis=1) < AROUND_COLOUR
    if past is not None:
        on_cushion = past(pts[free])
        cushion = (np.linalg.norm(d[:, 1:], axis=1) < AROUND_CUSHION_AB) & (
            lab[:, 0] >= AROUND_CUSHION_LIGHT * float(cloth_lab[0]))
        cloth = np.where(on_cushion, cloth | cushion, cloth)
    return float(cloth.mean())


def most_ball_like(image_bgr: np.ndarray, fits: list[BallFit], view: TableView,
                   params: Params) -> list[BallFit]:
    """``fits`` ordered from the most ball-like: where more than a table's ``MAX_BALLS`` were
    found (a hand or an arm over the table fits circles too), the ones to leave out. Edge
    support alone does not tell a ball from a hand: a ball half hidden or dark on a dark cloth
    fits fewer edges than a circle on a hand's fingers. So the fits with a sign of being no ball
    on the cloth come last — little cloth around them (under ``CLOTH_AROUND`` of the ring,
    :func:`_cloth_around`) or an inside that is part of a region off the cloth's colour spilling
    far past its outline (:func:`_spill`: a hand, an arm) — each group by support."""
    if len(fits) <= MAX_BALLS:
        return sorted(fits, key=lambda f: -f.support)
    past = _past_cushions(view.camera, params, view.border_sides)

    def doubts(f: BallFit) -> int:
        return (int(_cloth_around(image_bgr, f, fits, view.cloth_lab, past) < CLOTH_AROUND)
                + int(_spill(image_bgr, f, fits, view.cloth_lab) > SPILL_MAX))

    return sorted(fits, key=lambda f: (doubts(f), -f.support))


def _spill(image_bgr: np.ndarray, fit: BallFit, fits: list[BallFit],
           cloth_lab: np.ndarray) -> float:
    """How far the region off the cloth's colour (``AROUND_COLOUR``, lightness counted half)
    that ``fit``'s inside is part of reaches past its outline (1.2 radii on), in ball areas,
    within ``SPILL_REACH`` radii; the other ``fits`` (balls it touches) cut out. A ball on the
    cloth is an island (its shadow, a cue's tip beside it: a ball area or so); a circle fitted
    on a hand is part of the hand and the arm."""
    r = fit.radius_px
    h, w = image_bgr.shape[:2]
    x0, y0 = np.maximum(np.floor(fit.pixel - SPILL_REACH * r).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(fit.pixel + SPILL_REACH * r).astype(int) + 1, [w, h])
    if x1 <= x0 or y1 <= y0:
        return 0.0
    lab = cv2.cvtColor(image_bgr[y0:y1, x0:x1], cv2.COLOR_BGR2LAB).astype(np.float32)
    d = lab - np.asarray(cloth_lab, np.float32)
    d[..., 0] *= 0.5
    off = np.linalg.norm(d, axis=-1) >= AROUND_COLOUR
    yy, xx = np.mgrid[y0:y1, x0:x1]
    for g in fits:
        if g is not fit:
            off &= (xx - g.pixel[0]) ** 2 + (yy - g.pixel[1]) ** 2 >= (1.1 * g.radius_px) ** 2
    rr = (xx - fit.pixel[0]) ** 2 + (yy - fit.pixel[1]) ** 2
    _, comp = cv2.connectedComponents(off.astype(np.uint8), connectivity=8)
    inside = np.unique(comp[off & (rr < (0.95 * r) ** 2)])
    beyond = np.isin(comp, inside[inside > 0]) & (rr >= (1.2 * r) ** 2)
    return float(beyond.sum() / (math.pi * r * r))


def _free_scales(image_bgr, cam: Pinhole, fits: list[BallFit], params: Params,
                 min_edge: float, size: float) -> list[float]:
    """The size factors of the ``SIZE_SAMPLE`` best supported ``fits``, each refitted from where
    it was fitted with its size free (starting at ``size``); those that fit at all."""
    best = sorted(fits, key=lambda f: -f.support)[:SIZE_SAMPLE]
    if not best:
        return []
    free = fit_balls(image_bgr, cam, np.array([f.xy for f in best]), params, min_edge, True,
                     size)
    return [f.scale for f in free if f is not None]


def _photo_size(image_bgr, cam: Pinhole, fits: list[BallFit], params: Params,
                min_edge: float) -> float | None:
    """The balls' size against the camera's prediction where they look another size, else
    None: each of the ``SIZE_SAMPLE`` best supported fits refitted with its size free (from
    where it was fitted); their median size factor off by more than ``SIZE_OFF`` (a photo's
    edges lie a few percent inside the outline: 0.93-1.03 where the pose is right) is off.
    A free fit reaches ``SCALE_RANGE`` of where it starts: where the median lies at that
    range's end they are refitted once more from it (a pose predicting the balls 1.5× their
    size). Needs ``SIZE_BALLS`` balls at least."""
    size = 1.0
    for _ in range(SIZE_ROUNDS):
        scales = _free_scales(image_bgr, cam, fits, params, min_edge, size)
        if len(scales) < SIZE_BALLS:
            break
        found = float(np.median(scales))
        edge = min(abs(math.log(found / (size * r))) for r in SCALE_RANGE)
        size = found
        if edge > 0.5 * math.log(1 + SIZE_OFF):
            break  # well inside the range a free fit reaches: measured
    if abs(math.log(size)) <= math.log(1 + SIZE_OFF):
        return None
    return size


def _stands_out(image_bgr: np.ndarray, fit: BallFit) -> bool:
    """A ball's inside differs from the cloth around it (its paint, its highlight, its shaded
    side); a circle the edges fitted on bare cloth, a seam or a cue's shaft does not. Compared
    with the median of a ring just outside (robust to a ball touching it)."""
    r = fit.radius_px
    ang = np.linspace(0, 2 * math.pi, 32, endpoint=False)
    rings = {"in": np.linspace(0.1, 0.7, 5), "out": np.linspace(1.35, 1.8, 4)}
    lab = {}
    for name, radii in rings.items():
        pts = fit.pixel + (radii[:, None, None] * r) * np.stack([np.cos(ang), np.sin(ang)], -1)
        maps = pts.astype(np.float32)
        prof = cv2.remap(image_bgr, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
        lab[name] = cv2.cvtColor(prof, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float32)
    cloth = np.median(lab["out"], axis=0)
    far = np.linalg.norm(lab["in"] - cloth, axis=1)
    return float(np.percentile(far, 75)) >= STANDS_OUT


def _shadow_chroma(fit: BallFit, params: Params, open_sides: tuple = ()) -> float:
    """How far from the cloth's chromaticity an inside without a highlight must be to be a ball
    (:func:`_shadow`) at ``fit``'s place: ``EDGE_CHROMA`` within ``EDGE_REACH`` radii of a
    cushion line (where the cushions cast their shadows and the pockets open), else
    ``SHADOW_CHROMA``. The ``open_sides`` (the photo's border, no rail) cast no shadow."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    x, y = float(fit.xy[0]), float(fit.xy[1])
    gaps = {0: y, 1: L - x, 2: W - y, 3: x}  # distance from each side's cushion line
    near = min((g for side, g in gaps.items() if side not in open_sides), default=np.inf)
    return EDGE_CHROMA if near <= EDGE_REACH * R else SHADOW_CHROMA


def _shadow(image_bgr: np.ndarray, fit: BallFit, chroma: float = SHADOW_CHROMA) -> bool:
    """Whether the inside of ``fit`` is only the cloth around it, darker: a shadow (a cushion's,
    along its foot). A ball shows a sign of its own: a highlight (a
    glossy sphere mirrors the lights: pixels brighter than the cloth) or its paint (another
    chromaticity than the cloth's, which shading does not change). Here neither: the inside's
    brightest pixels (98th percentile, LAB L) no brighter than the cloth ring's median, and its
    median chromaticity within ``chroma`` of the ring's (``SHADOW_CHROMA``; at the table's edge
    more, :func:`_shadow_chroma`). An inside darker than
    ``SHADOW_LIGHT`` of the cloth (its median R + G + B) is never called a shadow: there the
    chromaticity is noise, and a small black ball on a light cloth shows no highlight either
    (``kkoch_tan_fixedcam``'s eight: 0.21 of the cloth, 0.09 off its chromaticity; the shadow
    at the far cushion's foot beside it: 0.38, 0.04)."""
    from vision.identify import chromaticity

    r = fit.radius_px
    ang = np.linspace(0, 2 * math.pi, 48, endpoint=False)
    rings = {"in": np.linspace(0.0, 0.75, 8), "out": np.linspace(1.3, 1.7, 3)}
    px = {}
    for name, radii in rings.items():
        pts = (fit.pixel + (radii[:, None, None] * r) * np.stack([np.cos(ang), np.sin(ang)], -1)
               ).astype(np.float32)
        px[name] = cv2.remap(image_bgr, pts[..., 0], pts[..., 1], cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE).reshape(-1, 3)
    light = {k: cv2.cvtColor(v.reshape(1, -1, 3), cv2.COLOR_BGR2LAB)[0, :, 0].astype(np.float32)
             for k, v in px.items()}
    if np.percentile(light["in"], 98) > np.median(light["out"]):
        return False  # a highlight
    if np.median(px["in"].astype(np.float32).sum(1)) < SHADOW_LIGHT * np.median(
            px["out"].astype(np.float32).sum(1)):
        return False  # too dark for its chromaticity to be read: a black ball (or a hole)
    cloth = np.median(chromaticity(px["out"]), axis=0)
    return float(np.median(np.linalg.norm(chromaticity(px["in"]) - cloth, axis=1))) < chroma


def _apart(size, R: float):
    """How far apart (m, in the plane of the ball centres) two fits must lie to be two balls:
    touching balls are ``2R·size`` apart; under a :class:`SizeField` the two fits' own sizes."""
    if isinstance(size, SizeField):
        return lambda f, g: R * (f.scale + g.scale) - OVERLAP_SLACK
    d = 2 * R * float(size) - OVERLAP_SLACK
    return lambda f, g: d


def _dedupe(fits: list[BallFit], apart) -> list[BallFit]:
    """Fits closer than ``apart(f, g)`` (m: a ball's diameter) are one ball: the best supported
    is kept."""
    kept: list[BallFit] = []
    for f in sorted(fits, key=lambda f: -f.support):
        if all(np.linalg.norm(f.xy - g.xy) > apart(f, g) for g in kept):
            kept.append(f)
    return kept


def _starts_around(xy: np.ndarray, R: float) -> list[np.ndarray]:
    """The point, then rings around it (a fit converges from about R/2 off the centre): 1 +
    ``RESEED_STARTS`` per ring of ``RESEED_REACH``."""
    starts = [xy]
    for reach in RESEED_REACH:
        starts += [xy + reach * R * np.array([math.cos(a), math.sin(a)])
                   for a in np.linspace(0, 2 * math.pi, RESEED_STARTS, endpoint=False)]
    return starts


def _unexplained_seeds(lab, far, mask, fits, r_min, scale, origin) -> list:
    """Full-resolution pixels of blob peaks (unlike the cloth) outside every fitted ball,
    largest first; ``lab``, ``far``: the working image's colours (:func:`_work_colours`)."""
    # against the local cloth colour (uneven light), a ball coloured like the cloth stands out
    # by its shading: the cloth's colour here is a blur of the pixels near the cloth's colour
    cloth = ((far < BLOB_COLOUR) & (mask > 0)).astype(np.float32)
    sigma = RESEED_LIGHT * max(r_min, 1.0)
    size = (2 * int(sigma) + 1,) * 2
    local = cv2.boxFilter(lab * cloth[..., None], -1, size)
    local /= cv2.boxFilter(cloth, -1, size)[..., None] + 1e-6
    unlike = (_distance(lab, local) > RESEED_COLOUR) & (mask > 0)
    unlike = cv2.morphologyEx(unlike.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    kx, ky = scale
    for f in fits:  # each fitted ball, with its shadow's rim, explains its pixels
        outline = (f.outline - origin + 0.5) * [kx, ky] - 0.5
        centre = outline.mean(axis=0)
        grown = centre + RESEED_GROW * (outline - centre)
        cv2.fillPoly(unlike, [np.round(grown).astype(np.int32)], 0)
    dist = cv2.distanceTransform(unlike, cv2.DIST_L2, 3)
    size = max(3, int(2 * r_min) | 1)
    peaks = (dist >= cv2.dilate(dist, np.ones((size, size), np.uint8)))
    peaks &= dist >= RESEED_BLOB * r_min
    ys, xs = np.nonzero(peaks)
    order = np.argsort(-dist[ys, xs])
    seeds = _thin([np.array([xs[i], ys[i]], float) for i in order], r_min)
    return [(q + 0.5) / [kx, ky] - 0.5 + origin for q in seeds]


def _thin(seeds: list, spacing: float) -> list:
    """Seeds in order, dropping any closer than ``spacing`` to one kept before it."""
    kept: list = []
    for q in seeds:
        if all((q[0] - k[0]) ** 2 + (q[1] - k[1]) ** 2 >= spacing * spacing for k in kept):
            kept.append(q)
    return kept


def _blob_seeds(far, mask, r_min: float) -> list:
    """Centres of blobs unlike the cloth (``far``: LAB distance from it; distance-transform
    peaks): seeds the Hough search misses (low-contrast outlines)."""
    unlike = far > BLOB_COLOUR
    unlike = (unlike & (mask > 0)).astype(np.uint8)
    dist = cv2.distanceTransform(unlike, cv2.DIST_L2, 3)
    size = max(3, int(2 * r_min) | 1)
    peaks = (dist >= cv2.dilate(dist, np.ones((size, size), np.uint8))) & (dist >= 0.45 * r_min)
    ys, xs = np.nonzero(peaks)
    return [np.array([x, y], float) for x, y in zip(xs, ys, strict=True)][:200]


def _to_plane(H_inv: np.ndarray, px: np.ndarray) -> np.ndarray:
    p = H_inv @ np.array([px[0], px[1], 1.0])
    return p[:2] / p[2]


def _to_plane_many(H_inv: np.ndarray, px: np.ndarray) -> np.ndarray:
    """(B, 2) pixels → (B, 2) points of the plane ``H_inv`` maps them to."""
    p = px @ H_inv[:, :2].T + H_inv[:, 2]
    return p[:, :2] / p[:, 2:3]


def _work_colours(work_bgr: np.ndarray, cloth_lab: np.ndarray):
    """The working image in LAB (float32) and each pixel's LAB distance from the cloth's."""
    lab = cv2.cvtColor(work_bgr, cv2.COLOR_BGR2LAB).astype(np.float32)
    return lab, _distance(lab, np.asarray(cloth_lab, np.float32))


def _distance(lab: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Per pixel, the LAB distance of ``lab`` (h, w, 3) from ``other`` (3,) or (h, w, 3)."""
    d = lab - other
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])


def _candidate_channel(lab: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Brightness (the dark rims between touching balls) mixed with the colour distance from
    the cloth (``dist``: balls as bright as the cloth), stretched to 8 bits."""
    mix = 0.6 * lab[..., 0] + 0.8 * dist
    return np.clip(mix * (255.0 / max(float(np.percentile(mix, 99.5)), 1.0)), 0, 255).astype(
        np.uint8
    )


def fit_ball(image_bgr, cam: Pinhole, xy0: np.ndarray, params: Params,
             min_edge: float = MIN_EDGE, free_scale: bool = False,
             scale: float = 1.0) -> BallFit | None:
    """Fit one sphere starting from table point ``xy0`` (m); None if the edges do not agree
    (:func:`fit_balls` for one start)."""
    return fit_balls(image_bgr, cam, np.asarray(xy0, float)[None], params, min_edge,
                     free_scale, scale)[0]


def fit_balls(image_bgr, cam: Pinhole, starts: np.ndarray, params: Params,
              min_edge: float = MIN_EDGE, free_scale: bool = False,
              scale: float = 1.0, open_sides: tuple = ()) -> list[BallFit | None]:
    """Fit one sphere from each table point of ``starts`` (B, 2) m, all at once (each fit's
    rays, edges and least squares are rows of the same arrays); per start its fit, or None
    where the edges do not agree.

    ``scale``: the silhouette's size, a factor on the camera's prediction; ``free_scale``: that
    size is fitted too (within ``SCALE_RANGE`` of ``scale``), for a camera whose pose predicts
    the balls' size wrongly (a table whose hidden rail was placed from the three in view, an
    outline off by a cushion). ``open_sides``: the outline's sides that are the photo's border,
    not a rail (:attr:`vision.table.TableView.border_sides`): the table goes on past them, so a
    centre fitted past their cushion line is no ball off the table; it is clamped onto the
    line (where along the rails in view the table ends is not seen)."""
    R = params.ball.radius
    L, W = params.table.length, params.table.width
    H_inv = np.linalg.inv(cam.plane_homography(R))
    xy = np.array(starts, float).reshape(-1, 2)
    n = len(xy)
    sizes = _sizes_at(scale, xy, R)
    field = isinstance(scale, SizeField) and not free_scale  # the size follows the centre
    lo_size, hi_size = sizes * SCALE_RANGE[0], sizes * SCALE_RANGE[1]
    lo, hi = np.array([R, R]), np.array([L - R, W - R])  # the ball centres' bounds on the table
    closed_lo, closed_hi = _open(lo, hi, open_sides)  # ... past the rails only
    reach_lo, reach_hi = _open(lo - 3 * R, hi + 3 * R, open_sides)  # a fit may wander to
    alive = np.ones(n, bool)  # not given up
    moving = np.ones(n, bool)  # not yet converged
    support = np.zeros(n)
    u_last = np.zeros((n, RAYS, 2))
    inliers_last = np.zeros((n, RAYS), bool)
    ok_last = np.zeros((n, RAYS), bool)
    for it in range(FIT_ITERATIONS):
        act = np.flatnonzero(alive & moving)
        if not len(act):
            break
        x, y = xy[act, 0], xy[act, 1]
        off = ~((reach_lo[0] < x) & (x < reach_hi[0]) & (reach_lo[1] < y) & (y < reach_hi[1]))
        alive[act[off]] = False
        act = act[~off]
        if not len(act):
            break
        if field:
            sizes[act] = scale.at(xy[act], R)
        centre_px, u, r_pred, measured, ok = _rays(image_bgr, cam, xy[act], R, min_edge,
                                                   sizes[act])
        resid = measured - r_pred
        r_mean = r_pred.mean(axis=1)
        base = np.maximum(1.0, INLIER_BAND * r_mean)
        # coarse to fine: wide Tukey weights first (a wide basin), then the inlier band
        c = np.maximum(base, TUKEY_SCHEDULE[min(it, len(TUKEY_SCHEDULE) - 1)] * r_mean / 3)
        c3 = 3 * c[:, None]
        wts = np.where(ok & (np.abs(resid) < c3), (1 - (resid / c3) ** 2) ** 2, 0.0)
        inliers = ok & (np.abs(resid) < base[:, None])
        sup = inliers.mean(axis=1)
        support[act], u_last[act], inliers_last[act], ok_last[act] = sup, u, inliers, ok
        # the size as a third unknown: the mean radius's change, px (as the centre's)
        design = np.concatenate([u, (r_pred / r_mean[:, None])[..., None]], -1) \
            if free_scale else u
        weighted = design * wts[..., None]
        A = np.einsum("brk,brl->bkl", weighted, design)
        bvec = np.einsum("brk,br->bk", weighted, resid)
        eig = np.linalg.eigvalsh(A)
        bad = (wts.sum(axis=1) < 6) | (eig[:, 0] <= 1e-3 * eig[:, -1])
        if it >= len(TUKEY_SCHEDULE):
            bad |= sup < GIVE_UP_SUPPORT  # not a ball: stop early
        alive[act[bad]] = False
        good = ~bad
        act, r_mean, c, base = act[good], r_mean[good], c[good], base[good]
        if not len(act):
            continue
        step = np.linalg.solve(A[good], bvec[good][..., None])[..., 0]
        delta = step[:, :2]
        if free_scale:
            grown = np.clip(sizes[act] * (1 + step[:, 2] / r_mean), lo_size[act], hi_size[act])
            delta_r = np.abs(grown - sizes[act]) * r_mean
            sizes[act] = grown
        else:
            delta_r = 0.0
        xy[act] = _to_plane_many(H_inv, centre_px[good] + delta)
        settled = (np.maximum(np.sqrt((delta * delta).sum(axis=1)), delta_r) < 0.05) & (c <= base)
        moving[act[settled]] = False
    out: list[BallFit | None] = [None] * n
    keep = []
    seen = xy.copy()  # where each ball is seen (its pixel and outline), before any clamping
    was_clamped = np.zeros(n, bool)
    for i in np.flatnonzero(alive & (support >= MIN_SUPPORT)):
        u, inl = u_last[i], inliers_last[i]
        if _max_gap(np.arctan2(u[inl, 1], u[inl, 0])) > math.radians(200) or _strip(ok_last[i]) \
                or not _closed(ok_last[i]):
            continue
        clamped = np.clip(xy[i], closed_lo, closed_hi)
        past = float(np.abs(clamped - xy[i]).max())
        whole = past <= OFF_TABLE_REACH * R and _against_cushion(xy[i], clamped, support[i],
                                                                  params)
        if past > OFF_TABLE_MARGIN and not whole:
            continue
        if OFF_TABLE_MARGIN >= past > CLAMP_CHECK and not whole and _support(
                image_bgr, cam, clamped, R, min_edge, sizes[i]) < MIN_SUPPORT:
            continue  # the edges fit a sphere inside the cushion (its face, a shadow), no ball
        clamped = np.clip(clamped, lo, hi)  # past an open side too
        was_clamped[i] = bool((clamped != xy[i]).any())
        xy[i] = clamped
        keep.append(i)
    if not keep:
        return out
    keep = np.array(keep)
    S = np.column_stack([seen[keep], np.full(len(keep), R)])
    sil, centre_px = _silhouettes(cam, S, R)
    outlines = centre_px[:, None] + sizes[keep, None, None] * (sil - centre_px[:, None])
    radii = np.sqrt(((outlines - centre_px[:, None]) ** 2).sum(-1)).mean(axis=1)
    depths = cam.depth(S)
    for j, i in enumerate(keep):
        out[i] = BallFit(xy[i].copy(), centre_px[j], float(radii[j]), outlines[j],
                         float(support[i]), float(depths[j]), float(sizes[i]),
                         bool(was_clamped[i]))
    return out


def _open(lo: np.ndarray, hi: np.ndarray, open_sides) -> tuple[np.ndarray, np.ndarray]:
    """The bounds ``lo``, ``hi`` (2,) on (x, y), without those of the ``open_sides`` (outline
    sides in table order: 0 the rail ``y = 0``, 1 ``x = L``, 2 ``y = W``, 3 ``x = 0``)."""
    lo, hi = lo.astype(float).copy(), hi.astype(float).copy()
    for side in open_sides:
        if side == 0:
            lo[1] = -np.inf
        elif side == 1:
            hi[0] = np.inf
        elif side == 2:
            hi[1] = np.inf
        elif side == 3:
            lo[0] = -np.inf
    return lo, hi


def _against_cushion(xy: np.ndarray, clamped: np.ndarray, support: float,
                     params: Params) -> bool:
    """Whether a fit whose centre ``xy`` lies past the cushion line (``clamped`` onto it) is a
    ball against the cushion seen through a frame whose line is a little off: a whole outline
    (``RESTART_BELOW`` support), its centre in no pocket's mouth and away from the pockets
    (:func:`_near_pocket`). Such a fit is clamped onto the line from up to ``OFF_TABLE_REACH``
    radii, without the check that it still fits its edges there (``CLAMP_CHECK``): where the
    line is off by a third of a radius, as by one, the clamped sphere fits the edges no more;
    its outline is where it is seen."""
    return bool(support >= RESTART_BELOW and table_state.in_pocket(xy[0], xy[1], params) < 0
                and not _near_pocket(clamped, params))


def _near_pocket(xy: np.ndarray, params: Params) -> bool:
    """Whether the table point ``xy`` lies within ``POCKET_CLEAR`` radii of a pocket's point
    (the corners of the cushion lines, the middles of the long ones: the geometry's pockets):
    where a ball past the cushion line is in the jaws or the pocket's net, not against a
    cushion."""
    pockets = table_geometry(params).pockets
    return bool((np.linalg.norm(pockets - xy, axis=1) < POCKET_CLEAR * params.ball.radius).any())


def _rays(image_bgr, cam: Pinhole, xy: np.ndarray, R: float, min_edge: float,
          scale: np.ndarray | float = 1.0):
    """The spheres at ``xy`` (B, 2) against the photo: their centres (B, 2 px), the rays' unit
    directions (B, RAYS, 2), the predicted (times ``scale``, per sphere or one) and the measured
    edge radius along each (B, RAYS), and which rays found an edge (B, RAYS)."""
    S = np.column_stack([xy, np.full(len(xy), R)])
    sil, centre_px = _silhouettes(cam, S, R)
    rel = sil - centre_px[:, None]
    r_pred = np.sqrt((rel * rel).sum(-1))
    u = rel / r_pred[..., None]
    r_pred = r_pred * np.broadcast_to(np.asarray(scale, float), (len(xy),))[:, None]
    measured, strength = _edges(image_bgr, centre_px, u, r_pred)
    # the edge is measured as the change over two samples along the ray: for a small ball they
    # lie under a pixel apart, where a soft edge changes proportionally less
    span = 2 * r_pred.mean(axis=1) * (SEARCH[1] - SEARCH[0]) / (STEPS - 1)
    ok = strength > np.maximum(MIN_EDGE_FLOOR, min_edge * np.minimum(1.0, span / EDGE_WIDTH))[
        :, None]
    return centre_px, u, r_pred, measured, ok


def _support(image_bgr, cam: Pinhole, xy: np.ndarray, R: float, min_edge: float,
             scale: float = 1.0) -> float:
    """Share of the rays whose edge lies within the inlier band of the sphere at ``xy``."""
    _, _, r_pred, measured, ok = _rays(image_bgr, cam, np.asarray(xy, float)[None], R,
                                       min_edge, scale)
    base = max(1.0, INLIER_BAND * float(r_pred.mean()))
    return float((ok & (np.abs(measured - r_pred) < base)).mean())


def _strip(edge: np.ndarray, half: int = STRIP_SECTOR) -> bool:
    """Whether the rays with an edge (``edge`` (RAYS,) in outline order) leave two opposite
    sectors of ``2·half + 1`` rays with no edge at all: the circle was fitted between the two
    sides of a straight band about a ball wide (a cushion's top seen far off, a cue's shaft, a
    rail), which continues along the band where a ball would have an outline. A ball has an
    edge all round — where it touches another ball or a cushion too (the dark crease, the
    shadow); only rays hidden by a ball or a cue in front lose theirs, never on two opposite
    sides at once."""
    n = len(edge)
    if n < 4 * half + 4:
        return False
    return bool((~np.asarray(edge, bool)[_sectors(n, half)].any(axis=1)).any())


def _closed(edge: np.ndarray) -> bool:
    """Whether the rays with an edge (``edge`` (RAYS,)) make a closed outline: at least
    ``CLOSED_OUTLINE`` of the rays find an edge somewhere in the search band, whatever its
    radius. A ball is a closed outline of its own colour: where something lies in front of it (a
    ball, a cue, a hand) that thing's own outline is the edge the ray finds, and where it
    touches a cushion the crease is one. A shadow along a cushion, a dark band at the cushion's
    foot or the cloth's texture has edges on its sides only: a circle fitted on it finds an
    edge on under half its rays (0.41 for the cushion's shadow of ``kento_navy_corner_oblique``;
    0.69 and more on every real ball found in the labelled photos and the rendered bench)."""
    return bool(np.asarray(edge, bool).mean() >= CLOSED_OUTLINE)


@lru_cache(maxsize=8)
def _sectors(n: int, half: int) -> np.ndarray:
    """(n // 2, 2 (2 half + 1)) ray indices of each pair of opposite sectors (:func:`_strip`)."""
    offsets = np.arange(-half, half + 1)
    k = np.arange(n // 2)[:, None]
    return np.concatenate([(k + offsets) % n, (k + n // 2 + offsets) % n], axis=1)


def _max_gap(angles: np.ndarray) -> float:
    if len(angles) < 2:
        return 2 * math.pi
    a = np.sort(angles)
    gaps = np.diff(np.concatenate([a, a[:1] + 2 * math.pi]))
    return float(gaps.max())


_T = np.linspace(SEARCH[0], SEARCH[1], STEPS)
_PRIOR = np.exp(-(((_T[1:-1] - 1.0) / EDGE_PRIOR) ** 2))  # prefer edges near the prediction


def _edges(image_bgr, centre_px, u, r_pred):
    """Strongest colour edge along each ray near the predicted radius: (radius px, strength),
    each (B, RAYS), for the spheres centred ``centre_px`` (B, 2) with rays ``u`` (B, RAYS, 2)."""
    b, m = r_pred.shape
    radii = r_pred[..., None] * _T  # (B, RAYS, STEPS)
    # one row of the remap per sphere (rows < SHRT_MAX)
    maps = [(centre_px[:, i, None, None] + u[:, :, None, i] * radii).astype(np.float32).reshape(
        b, m * STEPS) for i in (0, 1)]
    prof = cv2.remap(image_bgr, maps[0], maps[1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)
    # LAB in planes (3, rays, STEPS): each channel's samples contiguous along its ray
    lab = cv2.cvtColor(prof, cv2.COLOR_BGR2LAB).reshape(b * m, STEPS, 3).transpose(2, 0, 1)
    lab = lab.astype(np.float32, order="C")
    diff = lab[:, :, 2:] - lab[:, :, :-2]
    grad = np.sqrt(diff[0] * diff[0] + diff[1] * diff[1] + diff[2] * diff[2])
    # (central difference: rays, STEPS - 2); prefer the edge nearest the predicted outline
    # (stripes and numbers make inner edges)
    k = np.argmax(grad * _PRIOR, axis=1)
    n_rays, width = grad.shape
    at = np.arange(n_rays) * width
    flat = grad.reshape(-1)
    g0 = flat[at + np.maximum(k - 1, 0)]
    g1 = flat[at + k]
    g2 = flat[at + np.minimum(k + 1, width - 1)]
    denom = g0 - 2 * g1 + g2
    level = np.abs(denom) <= 1e-6
    frac = np.clip(0.5 * (g0 - g2) / np.where(level, 1.0, denom), -0.5, 0.5)
    frac[level] = 0.0
    idx = k + 1 + frac  # index into the samples (the central difference is centred at k + 1)
    step = (SEARCH[1] - SEARCH[0]) / (STEPS - 1)
    measured = r_pred.reshape(-1) * (SEARCH[0] + idx * step)
    # an outline is a step between two colours, a cloth's texture is not: the strength is also
    # at most the difference of the mean colours just either side of the edge
    planes = lab.reshape(3, -1)
    row = np.arange(n_rays) * STEPS

    def mean(first):  # mean colour (3, rays) of the STEP_SAMPLES samples from ``first`` on
        total = np.zeros((3, n_rays), np.float32)  # (those within the ray)
        count = np.zeros(n_rays, np.float32)
        for o in range(STEP_SAMPLES):
            j = first + o
            inside = (j >= 0) & (j < STEPS)
            total += planes[:, row + np.clip(j, 0, STEPS - 1)] * inside
            count += inside
        return total / count

    side = mean(k + 1 - STEP_SAMPLES) - mean(k + 2)
    strength = np.minimum(g1, np.sqrt(side[0] * side[0] + side[1] * side[1] + side[2] * side[2]))
    return measured.reshape(b, m), strength.reshape(b, m)
