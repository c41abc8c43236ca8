"""Ball detection in image space, for photos of unknown tables (broadcast views).

With no table dimensions and no camera pose, balls are found in the picture itself: the playing
field is the largest region of one hue (as in :mod:`vision.table`); inside it, blobs unlike the
cloth are balls where they are round and of the typical ball size, which is estimated from the
blobs themselves. Each is put in one of four categories — cue, eight, solid, stripe — from its
white share and colour (:mod:`vision.identify`'s features). Used by ``poolbot bench vision`` on the
real frames; the robot's own table goes through :func:`vision.detect`.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from vision.identify import describe
from vision.table import _cloth, _hue_near

UNLIKE_CLOTH = 30.0  # LAB distance from the local cloth colour that marks a ball pixel
PEAK_RANGE = (0.5, 1.6)  # distance-transform peak, in estimated ball radii
CUE_SHARE = 0.85  # white share of the cue ball, at least ...
CUE_GREY_SHARE, CUE_CHROMA = 0.45, 15.0  # ... or this much white with grey shading only
STRIPE_SHARE = 0.26  # white share of a stripe, at least (small balls blur the white band)
EIGHT_LIGHTNESS = 60.0  # LAB L (8-bit) of the eight ball's colour, at most
EIGHT_CHROMA = 22.0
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
    for k in order:
        p = np.array([xs[k], ys[k]], float)
        if all(np.linalg.norm(p - q) > 1.3 * radius for q in kept):
            kept.append(p)
    samples = [_disc(image_bgr, p, 0.8 * radius) for p in kept]
    looks = describe(samples)
    return [(p, radius, _category(look)) for p, look in zip(kept, looks, strict=True)]


def _typical_radius(mask: np.ndarray) -> float | None:
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    radii = []
    for i in range(1, n):
        w, h, area = stats[i, cv2.CC_STAT_WIDTH], stats[i, cv2.CC_STAT_HEIGHT], stats[
            i, cv2.CC_STAT_AREA]
        if area >= 30 and 0.7 <= w / h <= 1.4 and area >= 0.6 * w * h:
            radii.append(0.5 * (w + h) / 2)
    return float(np.median(radii)) if radii else None


def _disc(image_bgr, centre, r) -> np.ndarray:
    h, w = image_bgr.shape[:2]
    x0, x1 = int(max(0, centre[0] - r)), int(min(w, centre[0] + r + 1))
    y0, y1 = int(max(0, centre[1] - r)), int(min(h, centre[1] + r + 1))
    yy, xx = np.mgrid[y0:y1, x0:x1]
    inside = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= r * r
    return image_bgr[yy[inside], xx[inside]]


def _category(look) -> str:
    chroma = float(np.hypot(look.lab[1] - 128, look.lab[2] - 128))
    if look.white >= CUE_SHARE or (look.white >= CUE_GREY_SHARE and chroma <= CUE_CHROMA):
        return "cue"
    if look.lab[0] <= EIGHT_LIGHTNESS and chroma <= EIGHT_CHROMA:
        return "eight"
    return "stripe" if look.white >= STRIPE_SHARE else "solid"


def evaluate_frames(folder: Path) -> dict:
    """Recall, precision and category accuracy over the labelled frames under ``folder``."""
    from scipy.optimize import linear_sum_assignment

    labels = found = matched = right = frames = 0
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
        rows, cols = linear_sum_assignment(D)
        for r, c in zip(rows, cols, strict=True):
            if D[r, c] <= 0.6 * size[r]:
                matched += 1
                right += int(det[c][2] == cats[r])
    return {
        "frames": frames, "labels": labels, "detections": found,
        "recall": matched / max(labels, 1), "precision": matched / max(found, 1),
        "category": right / max(matched, 1),
    }
