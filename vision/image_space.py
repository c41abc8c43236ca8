"""Ball detection in image space, for photos of unknown tables (broadcast views).

With no table dimensions and no camera pose, balls are found in the picture itself: the playing
field is the largest region of one hue (as in :mod:`vision.table`); inside it, blobs unlike the
cloth are balls where they are round and of the typical ball size, which is estimated from the
blobs themselves. Pockets — dark holes on the field's edge, with rail beyond them and no lit
white — are left out. Each ball is put in one of four categories — cue, eight, solid, stripe —
jointly over the photo, white-balanced against the cue ball: the cue is the whitest ball, the
eight the darkest grey one (each at most once), and of the rest a ball is a stripe where enough
of it has the cue ball's colour (the white band), a solid where only its number disc and
highlight do. Used by ``poolbot bench vision`` on the real frames; the robot's own table goes
through :func:`vision.detect`.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from vision.table import _cloth, _hue_near

UNLIKE_CLOTH = 30.0  # LAB distance from the local cloth colour that marks a ball pixel
PEAK_RANGE = (0.5, 1.6)  # distance-transform peak, in estimated ball radii
EDGE_CAP = 60.0  # LAB distance from the cloth counted at most, for the outline fit
EDGE_RADIUS = 1.15  # ball radius: this times the median inscribed radius of the blobs
EDGE_ANGLES = 40  # points on a trial outline
EDGE_SEARCH = 0.5  # radii the centre may move from the blob's peak
EDGE_SIZES = (0.7, 1.3)  # a ball's radius, in typical radii (perspective)
SAME_BALL = 1.0  # fitted centres closer than this many radii are one ball
SAMPLE_SHRINK = 0.8  # colours are read inside this share of a ball's radius
POCKET_RING = (1.8, 2.6)  # radii: the ring around a blob looked at for rail beyond the field
POCKET_OUTSIDE = 0.05  # share of that ring off the field, at least, for a pocket ...
POCKET_BRIGHT = 0.46  # ... whose brightest tenth is darker than this share of the cue's white
CUE_PERCENTILE = 25  # the cue's whiteness: this percentile of its pixels' L - 2·chroma ...
CUE_WHITENESS = 90.0  # ... is at least this (8-bit LAB)
EIGHT_CHROMA = 24.0  # the eight ball: 90th-percentile LAB chroma at most ...
EIGHT_LIGHTNESS = 75.0  # ... and median LAB L at most
WHITE_AB = 25.0  # a pixel is the cue's white: within this LAB (a, b) distance of the cue ...
WHITE_L = 0.6  # ... and at least this share of the cue's lit lightness
STRIPE_WHITE = 0.12  # share of a ball in the cue's white, at least, for a stripe
CATEGORIES = {1: "cue", 2: "eight", 3: "solid", 4: "stripe"}


def find_balls_in_image(image_bgr: np.ndarray) -> list[tuple[np.ndarray, float, str]]:
    """[(centre (2,) px, radius px, category)] for every ball seen on the playing field."""
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
    hue, field = _cloth(hsv)
    field = cv2.erode(field, np.ones((5, 5), np.uint8))
    lab = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2LAB).astype(np.float32)
    cloth_px = _hue_near(hsv, hue) & (field > 0)
    # local cloth colour (lighting varies over a broadcast table): normalised blur
    m = cloth_px.astype(np.float32)
    sigma = max(image_bgr.shape[:2]) / 30
    num = cv2.GaussianBlur(lab * m[..., None], (0, 0), sigma)
    den = cv2.GaussianBlur(m, (0, 0), sigma)[..., None] + 1e-6
    local = num / den
    unlike = (np.linalg.norm(lab - local, axis=-1) > UNLIKE_CLOTH) & (field > 0)
    unlike = cv2.morphologyEx(unlike.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    radius = _typical_radius(unlike)
    if radius is None:
        return []
    dist = cv2.distanceTransform(unlike, cv2.DIST_L2, 3)
    size = max(3, int(1.6 * radius) | 1)
    peaks = (dist >= cv2.dilate(dist, np.ones((size, size), np.uint8)))
    peaks &= (dist >= PEAK_RANGE[0] * radius) & (dist <= PEAK_RANGE[1] * radius)
    ys, xs = np.nonzero(peaks)
    order = np.argsort(-dist[ys, xs])
    kept: list[np.ndarray] = []
    sizes: list[float] = []
    for k in order:
        p = np.array([xs[k], ys[k]], float)
        if all(np.linalg.norm(p - q) > 1.3 * radius for q in kept):
            kept.append(p)
            # the ball's own size: its inscribed radius (perspective shrinks far balls)
            sizes.append(float(np.clip(dist[ys[k], xs[k]] + 1, 0.6 * radius, 1.4 * radius)))
    far = np.minimum(np.linalg.norm(lab - local, axis=-1), EDGE_CAP)
    typical = EDGE_RADIUS * float(np.median(sizes)) if sizes else radius
    fitted = [_refine(far, p, typical) for p in kept]
    kept, sizes = [], []
    for centre, r, _ in sorted(fitted, key=lambda f: -f[2]):
        if all(np.linalg.norm(centre - q) > SAME_BALL * typical for q in kept):
            kept.append(centre)
            sizes.append(r)
    labs = [_disc(lab, p, SAMPLE_SHRINK * r) for p, r in zip(kept, sizes, strict=True)]
    cue = _cue(labs)
    white_l = float(np.percentile(labs[cue][:, 0], 75)) if cue is not None else 255.0
    keep = [not _pocket(field, p, r, px, white_l)
            for p, r, px in zip(kept, sizes, labs, strict=True)]
    kept, sizes, labs = ([v for v, k in zip(seq, keep, strict=True) if k]
                         for seq in (kept, sizes, labs))
    cats = categorise(labs)
    return list(zip(kept, sizes, cats, strict=True))


def _refine(far: np.ndarray, seed: np.ndarray, radius: float):
    """(centre (2,), radius, score) of the circle near ``seed`` whose inside is most unlike the
    cloth and whose outside least: the ball's outline, where the blob's peak is pulled by a
    shadow or by parts of the ball coloured like the cloth."""
    h, w = far.shape
    t = np.linspace(0, 2 * np.pi, EDGE_ANGLES, endpoint=False)
    u = np.stack([np.cos(t), np.sin(t)], 1)
    step = max(0.5, radius / 12)
    offs = np.arange(-EDGE_SEARCH * radius, EDGE_SEARCH * radius + 1e-9, step)
    gx, gy = np.meshgrid(offs, offs)
    centres = np.stack([seed[0] + gx.ravel(), seed[1] + gy.ravel()], 1)

    def at(q):
        x = np.clip(np.round(q[..., 0]).astype(int), 0, w - 1)
        y = np.clip(np.round(q[..., 1]).astype(int), 0, h - 1)
        return far[y, x]

    best = (seed, radius, -np.inf)
    for r in np.arange(EDGE_SIZES[0] * radius, EDGE_SIZES[1] * radius + 1e-9, step):
        score = (at(centres[:, None] + (r - 1.5) * u) - at(centres[:, None] + (r + 1.5) * u))
        score = score.mean(axis=1)
        k = int(np.argmax(score))
        if score[k] > best[2]:
            best = (centres[k], float(r), float(score[k]))
    return best


def categorise(labs: list[np.ndarray]) -> list[str]:
    """Cue / eight / solid / stripe for each ball of one photo, from its (N, 3) LAB pixels."""
    cats = ["solid"] * len(labs)
    if not labs:
        return cats
    cue = _cue(labs)
    if cue is not None:
        cats[cue] = "cue"
        ref = labs[cue]
        white_ab = np.median(ref[:, 1:], axis=0)
        white_l = float(np.percentile(ref[:, 0], 75))
    else:  # no cue ball in view: neutral white
        white_ab, white_l = np.array([128.0, 128.0]), 230.0
    eight, best = None, np.inf
    for i, px in enumerate(labs):
        if i == cue or len(px) == 0:
            continue
        c90 = float(np.percentile(_chroma(px), 90))
        l50 = float(np.median(px[:, 0]))
        score = c90 / EIGHT_CHROMA + l50 / EIGHT_LIGHTNESS
        if c90 <= EIGHT_CHROMA and l50 <= EIGHT_LIGHTNESS and score < best:
            eight, best = i, score
    if eight is not None:
        cats[eight] = "eight"
    for i, px in enumerate(labs):
        if cats[i] != "solid" or len(px) == 0:
            continue
        near = np.linalg.norm(px[:, 1:] - white_ab, axis=1) < WHITE_AB
        share = float((near & (px[:, 0] > WHITE_L * white_l)).mean())
        cats[i] = "stripe" if share >= STRIPE_WHITE else "solid"
    return cats


def _chroma(px: np.ndarray) -> np.ndarray:
    return np.hypot(px[:, 1] - 128, px[:, 2] - 128)


def _cue(labs: list[np.ndarray]) -> int | None:
    """The whitest ball, if it is white enough to be the cue: a low percentile of L − 2·chroma
    (a stripe seen from its white pole still shows its coloured band; the cue nowhere does)."""
    scores = [float(np.percentile(px[:, 0] - 2 * _chroma(px), CUE_PERCENTILE)) if len(px)
              else -np.inf for px in labs]
    if not scores:
        return None
    i = int(np.argmax(scores))
    return i if scores[i] >= CUE_WHITENESS else None


def _pocket(field, centre, r, px, white_l) -> bool:
    """A pocket: rail (off the field) just beyond it, and no lit white or highlight on it."""
    if len(px) == 0:
        return True
    h, w = field.shape
    reach = POCKET_RING[1] * r
    x0, x1 = int(max(0, centre[0] - reach)), int(min(w, centre[0] + reach + 1))
    y0, y1 = int(max(0, centre[1] - reach)), int(min(h, centre[1] + reach + 1))
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d2 = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2
    ring = (d2 >= (POCKET_RING[0] * r) ** 2) & (d2 <= reach**2)
    outside = float((field[y0:y1, x0:x1][ring] == 0).mean()) if ring.any() else 1.0
    bright = float(np.percentile(px[:, 0], 90))
    return outside >= POCKET_OUTSIDE and bright < POCKET_BRIGHT * white_l


def _typical_radius(mask: np.ndarray) -> float | None:
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    radii = []
    for i in range(1, n):
        w, h, area = stats[i, cv2.CC_STAT_WIDTH], stats[i, cv2.CC_STAT_HEIGHT], stats[
            i, cv2.CC_STAT_AREA]
        if area >= 30 and 0.7 <= w / h <= 1.4 and area >= 0.6 * w * h:
            radii.append(0.5 * (w + h) / 2)
    return float(np.median(radii)) if radii else None


def _disc(image, centre, r) -> np.ndarray:
    """(N, C) pixels of ``image`` within ``r`` of ``centre``."""
    h, w = image.shape[:2]
    x0, x1 = int(max(0, centre[0] - r)), int(min(w, centre[0] + r + 1))
    y0, y1 = int(max(0, centre[1] - r)), int(min(h, centre[1] + r + 1))
    yy, xx = np.mgrid[y0:y1, x0:x1]
    inside = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= r * r
    return image[yy[inside], xx[inside]]


def evaluate_frames(folder: Path) -> dict:
    """Recall, precision and category accuracy over the labelled frames under ``folder``.

    A detection matches a labelled ball when its centre lies within 0.6 box sizes of the box's
    centre; the matching is one-to-one and optimal (Hungarian) over the allowed pairs only.
    """
    from scipy.optimize import linear_sum_assignment

    labels = found = matched = right = frames = 0
    confusion: dict[str, dict[str, int]] = {}
    for png in sorted(Path(folder).glob("*/frame_*.png")):
        boxes_file = png.with_name(png.stem + "_bbox.txt")
        if not boxes_file.exists():
            continue
        image = cv2.imread(str(png), cv2.IMREAD_COLOR)
        if image is None:
            continue
        boxes = np.loadtxt(boxes_file, ndmin=2)
        truth = boxes[:, :2] + boxes[:, 2:4] / 2
        size = boxes[:, 2:4].max(axis=1)
        cats = [CATEGORIES.get(int(c), "?") for c in boxes[:, 4]]
        try:
            det = find_balls_in_image(image)
        except ValueError:  # BadInput: no field found
            det = []
        frames += 1
        labels += len(truth)
        found += len(det)
        if not det:
            continue
        pts = np.array([d[0] for d in det])
        D = np.linalg.norm(truth[:, None] - pts[None], axis=-1)
        allowed = D <= 0.6 * size[:, None]
        rows, cols = linear_sum_assignment(np.where(allowed, D, 1e6))
        for r, c in zip(rows, cols, strict=True):
            if allowed[r, c]:
                matched += 1
                right += int(det[c][2] == cats[r])
                row = confusion.setdefault(cats[r], {})
                row[det[c][2]] = row.get(det[c][2], 0) + 1
    return {
        "frames": frames, "labels": labels, "detections": found,
        "recall": matched / max(labels, 1), "precision": matched / max(found, 1),
        "category": right / max(matched, 1), "confusion": confusion,
    }
