"""Ball detection in image space, for photos of unknown tables (broadcast views).

With no table dimensions and no camera pose, balls are found in the picture itself: the playing
field is the largest region of one hue (as in :mod:`vision.table`); inside it, blobs unlike the
cloth are balls where they are round and of the typical ball size, which is estimated from the
blobs themselves. Pockets — dark holes on the field's edge, with rail beyond them and no lit white
— are left out. Each ball is put in one of four categories — cue, eight, solid, stripe — jointly
over the photo, white-balanced against the cue ball: the cue is the whitest ball, the eight the
darkest grey one (each at most once) — grey once the tint of the cloth around it is discounted,
which a glossy black ball mirrors and a dark paint (maroon, navy) does not. Each other ball's white
pixels (those much less saturated than the ball's own paint) are compared with the two things a
ball can show: a stripe ball's two white caps (``|n·axis| > STRIPE_BAND`` on the sphere, any axis)
or a solid's one number disc (any direction, also hidden), both blurred like the photo; the model
that fits better names the kind (:func:`stripe_evidence`). The kinds are then assigned jointly over
the photo, at most seven solids and seven stripes (an optimal assignment). Used by ``poolbot bench
vision`` on the real frames; the robot's own table goes through :func:`vision.detect`.
"""

from __future__ import annotations

from functools import lru_cache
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
# the stripe / solid models (geometry of the balls, as the synthetic camera paints them)
STRIPE_BAND = 0.5  # a stripe's white caps: |n·axis| above this on the unit sphere
NUMBER_DISC = np.radians(27.0)  # angular radius of a solid's white number disc
MODEL_GRID = 21  # a ball is resampled on this square grid over its fitted radius ...
MODEL_SHRINK = 0.9  # ... and compared with the models inside this share of the radius
MODEL_AXES = 400  # directions tried (near-uniform on the sphere) for a stripe's axis / a disc
BAND_DISCS = 8  # positions tried for a stripe's number disc, around the middle of its band
HALF_WHITE = 0.5  # a pixel is white where its saturation is under half the ball's paint's ...
WHITE_RAMP = 0.15  # ... a soft step, this wide in that ratio
PAINT_SATURATION = 0.3  # a ball's paint is at least this saturated (HSV), even a pale one
# Not fixed by geometry: the blur of the models (share of the radius; broadcast video is blurred
# and its colour subsampled) and the lit floor (share of the cue's lit level below which a grey
# pixel may be a shaded white cap or a shadow, and is left out). The defaults are the setting
# of BLUR_GRID × LIT_GRID best on all the labelled frames; the bench also picks it by
# leave-one-clip-out cross-validation and prints that held-out figure.
MODEL_BLUR = 0.25
LIT_FLOOR = 0.45
BLUR_GRID = (0.12, 0.18, 0.25, 0.35)
LIT_GRID = (0.25, 0.35, 0.45)
KIND_SLOTS = 7  # at most seven solids and seven stripes on a table
CATEGORIES = {1: "cue", 2: "eight", 3: "solid", 4: "stripe"}


def _find(image_bgr: np.ndarray):
    """(centres, radii, LAB pixels, local cloth colour (LAB, (3,)) beside each) of the balls on
    the playing field, before categories."""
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
        return [], [], [], []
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
    h, w = local.shape[:2]
    cloth = [local[int(np.clip(round(p[1]), 0, h - 1)), int(np.clip(round(p[0]), 0, w - 1))]
             for p in kept]
    return kept, sizes, labs, cloth


def find_balls_in_image(image_bgr: np.ndarray, blur: float = MODEL_BLUR,
                        lit: float = LIT_FLOOR) -> list[tuple[np.ndarray, float, str]]:
    """[(centre (2,) px, radius px, category)] for every ball seen on the playing field."""
    kept, sizes, labs, cloth = _find(image_bgr)
    evidence = ball_evidence(image_bgr, kept, sizes, labs, [(blur, lit)])[0]
    cats = categorise(labs, evidence, cloth)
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


def categorise(labs: list[np.ndarray], evidence=None, cloth=None) -> list[str]:
    """Cue / eight / solid / stripe for each ball of one photo, from its (N, 3) LAB pixels and
    its stripe ``evidence`` (:func:`stripe_evidence`; positive: the stripe model fits better).

    ``cloth``: the local cloth colour (LAB) beside each ball. Of the balls dark and grey enough
    to be the eight, the eight is the one least coloured once the cloth's own hue is discounted:
    the black ball is glossy and mirrors the cloth around it (a tint of the cloth's hue), while
    a dark paint (maroon, navy) keeps a hue of its own."""
    cats = ["solid"] * len(labs)
    if not labs:
        return cats
    cue = _cue(labs)
    if cue is not None:
        cats[cue] = "cue"
    eight, best = None, np.inf
    for i, px in enumerate(labs):
        if i == cue or len(px) == 0:
            continue
        c90 = float(np.percentile(_chroma(px), 90))
        l50 = float(np.median(px[:, 0]))
        own = c90 if cloth is None else float(np.percentile(_off_cloth(px, cloth[i]), 90))
        score = own / EIGHT_CHROMA + l50 / EIGHT_LIGHTNESS
        if c90 <= EIGHT_CHROMA and l50 <= EIGHT_LIGHTNESS and score < best:
            eight, best = i, score
    if eight is not None:
        cats[eight] = "eight"
    rest = [i for i, c in enumerate(cats) if c == "solid"]
    e = np.zeros(len(labs)) if evidence is None else np.asarray(evidence, float)
    for i, kind in zip(rest, assign_kinds(e[rest]), strict=True):
        cats[i] = kind
    return cats


def assign_kinds(evidence) -> list[str]:
    """Solid or stripe for each ball of one photo: the better-fitting model (evidence > 0:
    stripe), jointly, with at most :data:`KIND_SLOTS` of each — where a photo seems to hold
    more, the balls whose evidence is weakest give way (an optimal assignment over ball × slot
    costs, the cost of a slot being how far the evidence is on the other side)."""
    from scipy.optimize import linear_sum_assignment

    e = np.asarray(evidence, float).reshape(-1)
    if len(e) == 0:
        return []
    solid, stripe = np.maximum(e, 0.0), np.maximum(-e, 0.0)
    spare = max(0, len(e) - 2 * KIND_SLOTS)  # more balls than a table holds: no cap for those
    cost = np.column_stack([solid] * KIND_SLOTS + [stripe] * KIND_SLOTS
                           + [np.minimum(solid, stripe) + 1e3] * spare)
    rows, cols = linear_sum_assignment(cost)
    kinds = ["solid"] * len(e)
    for r, c in zip(rows, cols, strict=True):
        stripe_slot = KIND_SLOTS <= c < 2 * KIND_SLOTS or (c >= 2 * KIND_SLOTS and e[r] > 0)
        kinds[r] = "stripe" if stripe_slot else "solid"
    return kinds


def ball_evidence(image_bgr: np.ndarray, centres, radii, labs, settings) -> list[np.ndarray]:
    """Per (blur, lit floor) setting, each ball's :func:`stripe_evidence`, white-balanced
    against the cue ball (or, with no cue in view, the balls' brightest pixels)."""
    cue = _cue(labs) if labs else None
    if cue is not None:
        ref = _disc(image_bgr, centres[cue], SAMPLE_SHRINK * radii[cue]).astype(np.float32)
        ref = ref[ref.sum(1) >= np.percentile(ref.sum(1), 50)]
    else:
        ref = np.concatenate([_disc(image_bgr, p, SAMPLE_SHRINK * r).astype(np.float32)
                              for p, r in zip(centres, radii, strict=True)] or [np.ones((1, 3))])
        ref = ref[ref.sum(1) >= np.percentile(ref.sum(1), 99)]
    white = ref.mean(axis=0) + 1e-3
    gain, level = white.mean() / white, float(white.mean())
    grid, inside = _grid()
    looks = []
    for p, r in zip(centres, radii, strict=True):
        # each ball resampled from its own patch (as from the whole photo: the patch covers
        # the grid, and is cut only where the photo ends)
        patch, (x0, y0) = ball_patch(image_bgr, p, r)
        patch = patch.astype(np.float32)
        mx = (p[0] + grid[..., 0] * r).astype(np.float32) - np.float32(x0)
        my = (p[1] + grid[..., 1] * r).astype(np.float32) - np.float32(y0)
        px = cv2.remap(patch, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)[inside]
        px = px * gain
        hi, lo = px.max(axis=1), px.min(axis=1)
        looks.append(((hi - lo) / (hi + 1e-3), hi / level))
    return [np.array([stripe_evidence(sat, val, blur, lit) for sat, val in looks])
            for blur, lit in settings]


def stripe_evidence(saturation, value, blur: float = MODEL_BLUR, lit: float = LIT_FLOOR) -> float:
    """How much better a stripe ball's two white caps explain a ball's white pixels than a
    solid's number disc does (mean squared residual per lit pixel; > 0: a stripe).

    ``saturation`` (HSV, 0-1) and ``value`` (share of the cue's lit level) of the ball's
    white-balanced pixels on the model grid (:func:`_grid`, inside). A pixel is white where its
    saturation is under half the ball's paint's (its 90th percentile). A pixel darker than
    ``lit`` is left out unless it is saturated: a dark grey one may be a shaded white cap or
    a shadow, a dark coloured one is paint (a maroon or navy ball is mostly dark). Both models
    are tried in every orientation."""
    sat = np.asarray(saturation, float)
    paint = max(float(np.percentile(sat, 90)), PAINT_SATURATION)
    w = np.clip((HALF_WHITE - sat / paint) / WHITE_RAMP + 0.5, 0.0, 1.0)
    m = ((np.asarray(value, float) > lit) | (w < 0.5)).astype(float)
    if m.sum() < 10:
        return 0.0
    stripes, solids = _models(blur)
    base = float((m * w * w).sum())

    def best(models):
        return float((base - 2 * models @ (m * w) + (models * models) @ m).min())

    return (best(solids) - best(stripes)) / float(m.sum())


@lru_cache(maxsize=1)
def _grid():
    """(MODEL_GRID, MODEL_GRID, 2) offsets in ball radii, and the mask of those compared."""
    g = np.linspace(-1.0, 1.0, MODEL_GRID)
    u, v = np.meshgrid(g, g)
    return np.stack([u, v], -1), u * u + v * v <= MODEL_SHRINK**2


@lru_cache(maxsize=16)
def _models(blur: float) -> tuple[np.ndarray, np.ndarray]:
    """(stripes, solids): white (0-1) of each model on the grid's compared pixels — a stripe's
    caps for every axis, with its number disc on the band (seen at one of BAND_DISCS places,
    or not seen), a solid's number disc for every direction (and none seen); an orthographic
    view of the sphere, blurred by ``blur`` radii, cloth (not white) around it."""
    grid, inside = _grid()
    u, v = grid[..., 0], grid[..., 1]
    on_ball = u * u + v * v <= 1.0
    normal = np.stack([u, v, np.sqrt(np.clip(1 - u * u - v * v, 0, 1))], -1)
    k = np.arange(MODEL_AXES) + 0.5
    polar, turn = np.arccos(1 - 2 * k / MODEL_AXES), np.pi * (1 + 5**0.5) * k
    axes = np.stack([np.cos(turn) * np.sin(polar), np.sin(turn) * np.sin(polar),
                     np.cos(polar)], -1)
    sigma = blur * (MODEL_GRID - 1) / 2
    disc = np.cos(NUMBER_DISC)

    def paint(white):
        img = (white & on_ball).astype(np.float32)
        return (cv2.GaussianBlur(img, (0, 0), sigma) if sigma > 0 else img)[inside]

    stripes = []
    for a in axes[axes[:, 2] >= 0]:
        caps = np.abs(normal @ a) > STRIPE_BAND
        stripes.append(paint(caps))
        e1 = np.cross(a, [0.0, 0.0, 1.0]) if abs(a[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        for t in np.linspace(0, 2 * np.pi, BAND_DISCS, endpoint=False):
            d = np.cos(t) * e1 + np.sin(t) * e2
            if d[2] > 0.2:  # the disc faces the camera enough to be seen
                stripes.append(paint(caps | (normal @ d > disc)))
    solids = [paint(normal @ a > disc) for a in axes] + [np.zeros(int(inside.sum()), np.float32)]
    return np.array(stripes), np.array(solids)


def _chroma(px: np.ndarray) -> np.ndarray:
    return np.hypot(px[:, 1] - 128, px[:, 2] - 128)


def _off_cloth(px: np.ndarray, cloth) -> np.ndarray:
    """Each pixel's LAB chroma less its part along the cloth's hue (a reflection of the cloth)."""
    ab = px[:, 1:3] - 128.0
    tint = np.asarray(cloth, float)[1:3] - 128.0
    n = float(np.hypot(*tint))
    if n < 1e-6:
        return _chroma(px)
    tint /= n
    along = np.maximum(ab @ tint, 0.0)
    return np.linalg.norm(ab - along[:, None] * tint, axis=1)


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


def ball_patch(image, centre, r):
    """The part of ``image`` around a ball of radius ``r`` px at ``centre`` (with 2 px to spare,
    cut where the photo ends; the whole photo for a ball outside it) and its top-left corner
    ``(x0, y0)``: a ball's pixels read from it, not from the whole photo (a 12 MP photo's
    conversions cost 0.6 s)."""
    h, w = image.shape[:2]
    x0, y0 = max(0, int(np.floor(centre[0] - r)) - 2), max(0, int(np.floor(centre[1] - r)) - 2)
    x1, y1 = min(w, int(np.ceil(centre[0] + r)) + 3), min(h, int(np.ceil(centre[1] + r)) + 3)
    if x1 <= x0 or y1 <= y0:
        x0, y0, x1, y1 = 0, 0, w, h
    return image[y0:y1, x0:x1], (x0, y0)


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
    ``category`` is at the default setting (:data:`MODEL_BLUR`, :data:`LIT_FLOOR`);
    ``category_held_out`` is leave-one-clip-out: each clip (a folder: both its frames) is
    categorised at the setting of :data:`BLUR_GRID` × :data:`LIT_GRID` that is best on the other
    clips, so no frame is scored with a setting chosen on it; ``category_game_out`` holds out a
    whole match (the clips of one ``gameN``) at a time.
    """
    from scipy.optimize import linear_sum_assignment

    settings = [(MODEL_BLUR, LIT_FLOOR)] + [(b, f) for b in BLUR_GRID for f in LIT_GRID
                                            if (b, f) != (MODEL_BLUR, LIT_FLOOR)]
    labels = found = matched = frames = 0
    right: dict[str, np.ndarray] = {}  # clip -> right calls per setting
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
            centres, radii, labs, cloth = _find(image)
        except ValueError:  # BadInput: no field found
            centres, radii, labs, cloth = [], [], [], []
        frames += 1
        labels += len(truth)
        found += len(centres)
        clip = right.setdefault(png.parent.name, np.zeros(len(settings), int))
        if not centres:
            continue
        calls = [categorise(labs, ev, cloth)
                 for ev in ball_evidence(image, centres, radii, labs, settings)]
        D = np.linalg.norm(truth[:, None] - np.array(centres)[None], axis=-1)
        allowed = D <= 0.6 * size[:, None]
        rows, cols = linear_sum_assignment(np.where(allowed, D, 1e6))
        for r, c in zip(rows, cols, strict=True):
            if allowed[r, c]:
                matched += 1
                clip += [call[c] == cats[r] for call in calls]
                row = confusion.setdefault(cats[r], {})
                row[calls[0][c]] = row.get(calls[0][c], 0) + 1
    total = sum(right.values(), np.zeros(len(settings), int))
    held_out, chosen = 0, {}
    for name, clip in right.items():
        k = int(np.argmax(total - clip))  # best on the other clips (first of ties: the default)
        held_out += int(clip[k])
        chosen[name] = settings[k]
    # stricter: a whole match (``gameN``: same table, balls, light and camera) held out
    games: dict[str, np.ndarray] = {}
    for name, clip in right.items():
        games[name.split("_clip")[0]] = games.get(name.split("_clip")[0], 0) + clip
    game_out = sum(int(g[int(np.argmax(total - g))]) for g in games.values())
    return {
        "frames": frames, "labels": labels, "detections": found,
        "recall": matched / max(labels, 1), "precision": matched / max(found, 1),
        "category": int(total[0]) / max(matched, 1),
        "category_held_out": held_out / max(matched, 1),
        "category_game_out": game_out / max(matched, 1),
        "held_out_settings": {k: list(v) for k, v in chosen.items()},
        "confusion": confusion,
    }
