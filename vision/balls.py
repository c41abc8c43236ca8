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
   exactly, not by a rule of thumb.
3. *Acceptance*: a fit needs edges on a share of its outline (``MIN_SUPPORT``) spread around it
   and an inside unlike the cloth around it (``STANDS_OUT``: not bare cloth, a seam, a shadow);
   duplicates (fits closer than a radius) keep the better one; a centre inside a pocket's mouth
   is a ball fallen in (or in a net), not on the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from physics import table_state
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
RESEED_MAX = 12  # ... the largest few on the playing surface, each fitted from its peak and
# from RESEED_STARTS points on each ring around it
RESEED_STARTS = 6
RESEED_REACH = (0.4, 0.8)  # R: the rings of starts around the peak
RESEED_SUPPORT = 0.6  # support a second-pass fit needs (its blob had no ball on a first look)
RESEED_GROW = 1.15  # a fitted ball explains the pixels within this share beyond its outline
RESEED_COLOUR = 8.0  # LAB distance from the local cloth colour of an unexplained blob pixel
RESEED_LIGHT = 4.0  # radii: the scale over which the light on the cloth is taken as even
STANDS_OUT = 14.0  # LAB units: a ball's inside (75th percentile) this far from the cloth, at least
OFF_TABLE_MARGIN = 0.012  # m a fitted centre may lie past the cushion line (clamped back)
CLAMP_CHECK = 0.003  # m: a centre clamped back further must still fit its edges there
SCALE_RANGE = (0.8, 1.25)  # a ball's size fitted freely: within this factor of where it starts
SIZE_ROUNDS = 2  # rounds of the photo's size measurement (each from the last one's median)
SIZE_LADDER = (0.6, 0.77, 1.3, 1.7)  # sizes tried where the table is cut and the size is unclear
SIZE_OFF = 0.1  # the balls' median free size this far off the prediction: the pose is off ...
SIZE_BALLS = 3  # ... judged on this many balls at least
SIZE_SAMPLE = 8  # ... and on at most this many (the best supported)
WEAK_SUPPORT = 0.45  # a fit with edges on less of its outline than this ...
CLOTH_AROUND = 0.7  # ... must have the cloth on this share of a ring around it at least
AROUND = (1.3, 1.5, 1.7)  # radii: the ring (past a ball's soft edge and its contact shadow)
AROUND_COLOUR = 20.0  # LAB distance (lightness half) from the cloth's colour of cloth pixels
STRIP_SECTOR = 3  # rays either side of an axis (of RAYS): no edge at all in both opposite
# sectors of 2·this + 1 rays (about 40° each) is a strip, not a ball (below)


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


def silhouette(cam: Pinhole, centre: np.ndarray, R: float, n: int = RAYS) -> np.ndarray:
    """(n, 2) pixels of the outline of the sphere ``centre`` (3,), radius ``R``."""
    C = cam.centre
    v = centre - C
    d = np.linalg.norm(v)
    axis = v / d
    # the circle of grazing points: centre S - axis*R^2/d, radius R*sqrt(1 - R^2/d^2)
    ring_c = centre - axis * (R * R / d)
    ring_r = R * math.sqrt(max(1 - R * R / (d * d), 1e-9))
    a = np.array([axis[1], -axis[0], 0.0])  # axis × z
    if a @ a < 1e-12:
        a = np.array([0.0, axis[2], -axis[1]])  # axis × x
    a /= math.sqrt(a @ a)
    b = np.array([axis[1] * a[2] - axis[2] * a[1], axis[2] * a[0] - axis[0] * a[2],
                  axis[0] * a[1] - axis[1] * a[0]])
    ang = np.linspace(0, 2 * math.pi, n, endpoint=False)
    pts = ring_c + ring_r * (np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b)
    out = cam.project(pts)
    # order the outline by image angle around the projected centre
    p = cam.project(centre)
    order = np.argsort(np.arctan2(out[:, 1] - p[1], out[:, 0] - p[0]))
    return out[order]


def find_balls(image_bgr: np.ndarray, view: TableView, params: Params) -> list[BallFit]:
    """Every ball on the cloth, fitted; unordered, not yet identified.

    Where the balls fitted first are another size than the camera predicts (its pose is off: a
    hidden rail placed from the three in view, an outline off by a cushion), the photo's size
    factor is measured on them (:func:`_photo_size`) and the whole search is run again with the
    predicted outlines that much larger or smaller."""
    fits = _find_at(image_bgr, view, params, 1.0)
    size = _photo_size(image_bgr, view.camera, fits, params, MIN_EDGE)
    if size is None and view.cut_sides:
        size = _size_from_ladder(image_bgr, view, params, fits)
    if size is not None:
        fits = _find_at(image_bgr, view, params, size)
    return fits


def _completeness(fits: list[BallFit]) -> float:
    """How completely the fits' outlines are explained by edges: the sum of each fit's support
    to the fourth power (whole outlines count, scattered partial ones little)."""
    return float(sum(f.support**4 for f in fits))


def _size_from_ladder(image_bgr, view: TableView, params: Params,
                      fits: list[BallFit]) -> float | None:
    """Where the table is cut by the photo's edge (its pose rests on fewer rails) and the balls
    fitted at the predicted size are too wrong to measure theirs (each free fit stays stuck on
    a wrong outline: a number disc, two balls at once), the size of ``SIZE_LADDER`` at which
    the whole search's outlines are the most complete (:func:`_completeness`), refined by the
    free fits of its best balls; None where the prediction is best."""
    best = (_completeness(fits), 1.0, fits)
    for size in SIZE_LADDER:
        found = _find_at(image_bgr, view, params, size)
        score = _completeness(found)
        if score > best[0]:
            best = (score, size, found)
    if best[1] == 1.0:
        return None
    size = best[1]
    scales = _free_scales(image_bgr, view.camera, best[2], params, MIN_EDGE, size)
    return float(np.median(scales)) if len(scales) >= SIZE_BALLS else size


def _find_at(image_bgr: np.ndarray, view: TableView, params: Params,
             size: float) -> list[BallFit]:
    """One search, the camera's predicted outlines times ``size`` (1: as predicted); where
    ``size`` is not 1, the seeds that found no ball are fitted again with the size free."""
    cam = view.camera
    R = params.ball.radius
    L, W = params.table.length, params.table.width
    H_centre = cam.plane_homography(R)
    H_inv = np.linalg.inv(H_centre)
    # expected radius over the table
    grid = np.array([[x, y, R] for x in np.linspace(R, L - R, 5) for y in np.linspace(R, W - R, 3)])
    radii = size * cam.f * R / cam.depth(grid)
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
    channel = _candidate_channel(work, view.cloth_lab)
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
    seeds += _blob_seeds(work, view.cloth_lab, mask, r_min * k)
    seeds = _thin(seeds, SEED_SPACING * r_min * k)
    ky, kx = work.shape[0] / crop.shape[0], work.shape[1] / crop.shape[1]
    starts = (np.array(seeds).reshape(-1, 2) + 0.5) / [kx, ky] - 0.5 + [x0, y0]
    min_edge = MIN_EDGE
    fits: list[BallFit] = []
    failed = []
    for px in starts:
        if any(np.linalg.norm(px - f.pixel) < SEED_SKIP * f.radius_px for f in fits):
            continue  # this ball is already fitted
        fit = fit_ball(image_bgr, cam, _to_plane(H_inv, px), params, min_edge, scale=size)
        if fit is not None and fit.support < RESTART_BELOW:
            fit = _restart(image_bgr, cam, fit, params, min_edge, size)
        if fit is not None:
            fits.append(fit)
        else:
            failed.append(px)
    if size != 1.0:
        # the balls are not the size the camera predicts: the seeds that found no ball of the
        # size measured on the others are fitted again with their own size free
        for px in failed:
            if any(np.linalg.norm(px - f.pixel) < SEED_SKIP * f.radius_px for f in fits):
                continue
            fit = fit_ball(image_bgr, cam, _to_plane(H_inv, px), params, min_edge, True, size)
            if fit is not None and fit.support >= RESEED_SUPPORT:
                fits.append(fit)
    # in the plane of the ball centres a ball is 2R·size across: touching balls are that far
    apart = 2 * R * size - OVERLAP_SLACK
    kept = _dedupe(fits, apart)
    # second pass: blobs no fitted ball explains (a seed that started too far off the centre,
    # e.g. on a stripe's white cap or between touching balls), fitted from several starts
    reseeds = [_to_plane(H_inv, px) for px in _unexplained_seeds(
        work, view.cloth_lab, mask, kept, r_min * k, (kx, ky), (x0, y0))]
    reseeds = [xy for xy in reseeds if R <= xy[0] <= L - R and R <= xy[1] <= W - R]
    for xy in reseeds[:RESEED_MAX]:  # on the playing surface: not a pocket, not the rail
        best = None
        # a ball of another size than the rest (an English set's smaller cue ball) fits no
        # outline of theirs: where none fits, its size is fitted too
        for free in (False, True):
            for start in _starts_around(xy, R * size):
                fit = fit_ball(image_bgr, cam, start, params, min_edge, free, size)
                if fit is not None and (best is None or fit.support > best.support):
                    best = fit
                if best is not None and best.support >= RESTART_BELOW:
                    break
            if best is not None and best.support >= RESEED_SUPPORT:
                break
        if best is not None and best.support >= RESEED_SUPPORT and all(
                np.linalg.norm(best.xy - g.xy) > apart for g in kept):
            kept.append(best)  # a new ball, never one in place of a ball fitted before
    kept = [f for f in kept if table_state.in_pocket(f.xy[0], f.xy[1], params) < 0
            and _stands_out(image_bgr, f)]
    return [f for f in kept if f.support >= WEAK_SUPPORT
            or _cloth_around(image_bgr, f, kept, view.cloth_lab) >= CLOTH_AROUND]


def _cloth_around(image_bgr: np.ndarray, fit: BallFit, fits: list[BallFit],
                  cloth_lab: np.ndarray) -> float:
    """Share of a ring just outside ``fit`` (``AROUND`` radii), less the parts inside the other
    ``fits`` (balls it touches), that is the cloth's colour (within ``AROUND_COLOUR``,
    lightness counted half: shading). A ball partly hidden (a hand, a cue) or against a cushion
    keeps the cloth around the rest of its edge; a weak fit on a hand's knuckles, in a pocket's
    hole or on a cushion beside it has little."""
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
    d = cv2.cvtColor(prof, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float32) - cloth_lab
    d[:, 0] *= 0.5
    return float((np.linalg.norm(d, axis=1) < AROUND_COLOUR).mean())


def _free_scales(image_bgr, cam: Pinhole, fits: list[BallFit], params: Params,
                 min_edge: float, size: float) -> list[float]:
    """The size factors of the ``SIZE_SAMPLE`` best supported ``fits``, each refitted from where
    it was fitted with its size free (starting at ``size``); those that fit at all."""
    out = []
    for f in sorted(fits, key=lambda f: -f.support)[:SIZE_SAMPLE]:
        free = fit_ball(image_bgr, cam, f.xy, params, min_edge, True, size)
        if free is not None:
            out.append(free.scale)
    return out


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


def _dedupe(fits: list[BallFit], apart: float) -> list[BallFit]:
    """Fits closer than ``apart`` (m: a ball's diameter) are one ball: the best supported is
    kept."""
    kept: list[BallFit] = []
    for f in sorted(fits, key=lambda f: -f.support):
        if all(np.linalg.norm(f.xy - g.xy) > apart for g in kept):
            kept.append(f)
    return kept


def _starts_around(xy: np.ndarray, R: float) -> list[np.ndarray]:
    """The point, then rings around it (a fit converges from about R/2 off the centre)."""
    starts = [xy]
    for reach in RESEED_REACH:
        starts += [xy + reach * R * np.array([math.cos(a), math.sin(a)])
                   for a in np.linspace(0, 2 * math.pi, RESEED_STARTS, endpoint=False)]
    return starts


def _unexplained_seeds(work_bgr, cloth_lab, mask, fits, r_min, scale, origin) -> list:
    """Full-resolution pixels of blob peaks (unlike the cloth) outside every fitted ball,
    largest first."""
    lab = cv2.cvtColor(work_bgr, cv2.COLOR_BGR2LAB).astype(np.float32)
    far = np.linalg.norm(lab - cloth_lab.astype(np.float32), axis=-1)
    # against the local cloth colour (uneven light), a ball coloured like the cloth stands out
    # by its shading: the cloth's colour here is a blur of the pixels near the cloth's colour
    cloth = ((far < BLOB_COLOUR) & (mask > 0)).astype(np.float32)
    sigma = RESEED_LIGHT * max(r_min, 1.0)
    size = (2 * int(sigma) + 1,) * 2
    local = cv2.boxFilter(lab * cloth[..., None], -1, size)
    local /= cv2.boxFilter(cloth, -1, size)[..., None] + 1e-6
    unlike = (np.linalg.norm(lab - local, axis=-1) > RESEED_COLOUR) & (mask > 0)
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


def _restart(image_bgr, cam: Pinhole, fit: BallFit, params: Params,
             min_edge: float = MIN_EDGE, size: float = 1.0) -> BallFit:
    """The best of fits started around a weak one (a wrong local optimum: a shadow, a stripe)."""
    R = params.ball.radius * size
    best = fit
    for a in np.linspace(0, 2 * math.pi, 6, endpoint=False):
        start = fit.xy + 0.4 * R * np.array([math.cos(a), math.sin(a)])
        other = fit_ball(image_bgr, cam, start, params, min_edge, scale=size)
        if other is not None and other.support > best.support:
            best = other
    return best


def _blob_seeds(work_bgr, cloth_lab, mask, r_min: float) -> list:
    """Centres of blobs unlike the cloth (distance-transform peaks): seeds the Hough search
    misses (low-contrast outlines)."""
    lab = cv2.cvtColor(work_bgr, cv2.COLOR_BGR2LAB).astype(np.float32)
    unlike = (np.linalg.norm(lab - cloth_lab.astype(np.float32), axis=-1) > BLOB_COLOUR)
    unlike = (unlike & (mask > 0)).astype(np.uint8)
    dist = cv2.distanceTransform(unlike, cv2.DIST_L2, 3)
    size = max(3, int(2 * r_min) | 1)
    peaks = (dist >= cv2.dilate(dist, np.ones((size, size), np.uint8))) & (dist >= 0.45 * r_min)
    ys, xs = np.nonzero(peaks)
    return [np.array([x, y], float) for x, y in zip(xs, ys, strict=True)][:200]


def _to_plane(H_inv: np.ndarray, px: np.ndarray) -> np.ndarray:
    p = H_inv @ np.array([px[0], px[1], 1.0])
    return p[:2] / p[2]


def _candidate_channel(work_bgr: np.ndarray, cloth_lab: np.ndarray) -> np.ndarray:
    lab = cv2.cvtColor(work_bgr, cv2.COLOR_BGR2LAB).astype(np.float32)
    dist = np.linalg.norm(lab - cloth_lab.astype(np.float32), axis=-1)
    mix = 0.6 * lab[..., 0] + 0.8 * dist
    return np.clip(mix * (255.0 / max(float(np.percentile(mix, 99.5)), 1.0)), 0, 255).astype(
        np.uint8
    )


def fit_ball(image_bgr, cam: Pinhole, xy0: np.ndarray, params: Params,
             min_edge: float = MIN_EDGE, free_scale: bool = False,
             scale: float = 1.0) -> BallFit | None:
    """Fit one sphere starting from table point ``xy0`` (m); None if the edges do not agree.

    ``scale``: the silhouette's size, a factor on the camera's prediction; ``free_scale``: that
    size is fitted too (within ``SCALE_RANGE`` of ``scale``), for a camera whose pose predicts
    the balls' size wrongly (a table whose hidden rail was placed from the three in view, an
    outline off by a cushion)."""
    R = params.ball.radius
    L, W = params.table.length, params.table.width
    H_inv = np.linalg.inv(cam.plane_homography(R))
    xy = np.asarray(xy0, float).copy()
    support = 0.0
    bounds = (scale * SCALE_RANGE[0], scale * SCALE_RANGE[1])
    for it in range(FIT_ITERATIONS):
        if not (-2 * R < xy[0] < L + 2 * R and -2 * R < xy[1] < W + 2 * R):
            return None
        centre_px, u, r_pred, measured, ok = _rays(image_bgr, cam, xy, R, min_edge, scale)
        resid = measured - r_pred
        r_mean = float(r_pred.mean())
        base = max(1.0, INLIER_BAND * r_mean)
        # coarse to fine: wide Tukey weights first (a wide basin), then the inlier band
        c = max(base, TUKEY_SCHEDULE[min(it, len(TUKEY_SCHEDULE) - 1)] * r_mean / 3)
        wts = np.where(ok & (np.abs(resid) < 3 * c), (1 - (resid / (3 * c)) ** 2) ** 2, 0.0)
        inliers = ok & (np.abs(resid) < base)
        support = float(inliers.mean())
        if wts.sum() < 6:
            return None
        # the size as a third unknown: the mean radius's change, px (as the centre's)
        design = np.column_stack([u, r_pred / r_mean]) if free_scale else u
        A = (design * wts[:, None]).T @ design
        bvec = (design * wts[:, None]).T @ resid
        eig = np.linalg.eigvalsh(A)
        if eig[0] <= 1e-3 * eig[-1]:
            return None
        if it >= len(TUKEY_SCHEDULE) and support < GIVE_UP_SUPPORT:
            return None  # not a ball: stop early
        step = np.linalg.solve(A, bvec)
        delta = step[:2]
        if free_scale:
            grown = float(np.clip(scale * (1 + step[2] / r_mean), *bounds))
            delta_r, scale = abs(grown - scale) * r_mean, grown
        else:
            delta_r = 0.0
        xy = _to_plane(H_inv, centre_px + delta)
        if max(np.linalg.norm(delta), delta_r) < 0.05 and c <= base:
            break
    if support < MIN_SUPPORT:
        return None
    angles = np.arctan2(u[inliers, 1], u[inliers, 0])
    if _max_gap(angles) > math.radians(200) or _strip(ok):
        return None
    if not (R - OFF_TABLE_MARGIN <= xy[0] <= L - R + OFF_TABLE_MARGIN
            and R - OFF_TABLE_MARGIN <= xy[1] <= W - R + OFF_TABLE_MARGIN):
        return None
    clamped = np.clip(xy, [R, R], [L - R, W - R])
    if np.linalg.norm(clamped - xy) > CLAMP_CHECK and _support(
            image_bgr, cam, clamped, R, min_edge, scale) < MIN_SUPPORT:
        return None  # the edges fit a sphere inside the cushion (its face, a shadow), no ball
    xy = clamped
    S = np.array([xy[0], xy[1], R])
    centre_px = cam.project(S)
    outline = centre_px + scale * (silhouette(cam, S, R) - centre_px)
    return BallFit(xy, centre_px, float(np.linalg.norm(outline - centre_px, axis=1).mean()),
                   outline, support, float(cam.depth(S)), scale)


def _rays(image_bgr, cam: Pinhole, xy: np.ndarray, R: float, min_edge: float,
          scale: float = 1.0):
    """The sphere at ``xy`` against the photo: its centre (px), the rays' unit directions, the
    predicted (times ``scale``) and the measured edge radius along each, and which rays found
    an edge."""
    S = np.array([xy[0], xy[1], R])
    centre_px = cam.project(S)
    rel = silhouette(cam, S, R) - centre_px
    r_pred = np.linalg.norm(rel, axis=1)
    u = rel / r_pred[:, None]
    r_pred = r_pred * scale
    measured, strength = _edges(image_bgr, centre_px, u, r_pred)
    # the edge is measured as the change over two samples along the ray: for a small ball they
    # lie under a pixel apart, where a soft edge changes proportionally less
    span = 2 * r_pred.mean() * (SEARCH[1] - SEARCH[0]) / (STEPS - 1)
    ok = strength > max(MIN_EDGE_FLOOR, min_edge * min(1.0, span / EDGE_WIDTH))
    return centre_px, u, r_pred, measured, ok


def _support(image_bgr, cam: Pinhole, xy: np.ndarray, R: float, min_edge: float,
             scale: float = 1.0) -> float:
    """Share of the rays whose edge lies within the inlier band of the sphere at ``xy``."""
    _, _, r_pred, measured, ok = _rays(image_bgr, cam, xy, R, min_edge, scale)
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
    offsets = np.arange(-half, half + 1)
    for k in range(n // 2):
        sector = np.concatenate([(k + offsets) % n, (k + n // 2 + offsets) % n])
        if not edge[sector].any():
            return True
    return False


def _max_gap(angles: np.ndarray) -> float:
    if len(angles) < 2:
        return 2 * math.pi
    a = np.sort(angles)
    gaps = np.diff(np.concatenate([a, a[:1] + 2 * math.pi]))
    return float(gaps.max())


def _edges(image_bgr, centre_px, u, r_pred):
    """Strongest colour edge along each ray near the predicted radius: (radius px, strength)."""
    t = np.linspace(SEARCH[0], SEARCH[1], STEPS)
    radii = r_pred[:, None] * t[None, :]
    pts = centre_px + u[:, None, :] * radii[..., None]
    maps = pts.astype(np.float32)
    prof = cv2.remap(image_bgr, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)
    lab = cv2.cvtColor(prof, cv2.COLOR_BGR2LAB).astype(np.float32)
    grad = np.linalg.norm(lab[:, 2:] - lab[:, :-2], axis=-1)  # central difference, (rays, S-2)
    # prefer the edge nearest the predicted outline (stripes and numbers make inner edges)
    prior = np.exp(-(((t[1:-1] - 1.0) / EDGE_PRIOR) ** 2))
    k = np.argmax(grad * prior, axis=1)
    rows = np.arange(len(k))
    g0 = grad[rows, np.clip(k - 1, 0, grad.shape[1] - 1)]
    g1 = grad[rows, k]
    g2 = grad[rows, np.clip(k + 1, 0, grad.shape[1] - 1)]
    denom = g0 - 2 * g1 + g2
    safe = np.where(np.abs(denom) > 1e-6, denom, 1.0)
    frac = np.where(np.abs(denom) > 1e-6, 0.5 * (g0 - g2) / safe, 0.0)
    frac = np.clip(frac, -0.5, 0.5)
    idx = k + 1 + frac  # index into t (central difference is centred at k + 1)
    step = (SEARCH[1] - SEARCH[0]) / (STEPS - 1)
    measured = r_pred * (SEARCH[0] + idx * step)
    # an outline is a step between two colours, a cloth's texture is not: the strength is also
    # at most the difference of the mean colours just either side of the edge
    n = lab.shape[1]
    total = np.concatenate([np.zeros((len(k), 1, 3), np.float32), np.cumsum(lab, axis=1)], 1)

    def mean(a, b):  # mean colour of samples [a, b) of each ray
        a, b = np.clip(a, 0, n - 1), np.clip(b, 1, n)
        return (total[rows, b] - total[rows, a]) / (b - a)[:, None]

    side = np.linalg.norm(mean(k + 1 - STEP_SAMPLES, k + 1)
                          - mean(k + 2, k + 2 + STEP_SAMPLES), axis=-1)
    return measured, np.minimum(g1, side)
