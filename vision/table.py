"""Finding the table in a photo: cloth segmentation, the four rail lines, the camera pose.

The cloth is the largest region of one hue (any colour). Its outline — where the cloth-covered
cushions meet the wooden rails — is a rectangle ``cushion_width`` outside the cushion noses, at
the nose height (``params.camera``). The four lines are the longest edges of that outline's convex
hull (so that pockets, balls on the cushions and a cue across the rail, which notch the outline,
do not pull them), refined at full resolution, and intersected. The four corners give the
homography of that plane and the camera pose (:func:`vision.camera.pose_from_homography`).

Which corner is the origin: a table is symmetric, so the photo alone cannot tell the ends apart.
The convention (DESIGN.md's frame seen from the default camera on the ``y < 0`` side): the
camera stands on the ``y < 0`` side of the table's long axis; where it is too close to that axis
to tell (top-down views), the rail ``y = 0`` is the long rail lower in the picture. A
saved calibration — the four outline corners in pixels, in table order (0: the corner at
``(-cw, -cw)``, 1: ``(L + cw, -cw)``, 2: ``(L + cw, W + cw)``, 3: ``(-cw, W + cw)``), e.g. clicked
once for a fixed camera — overrides the search and fixes the ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from physics.errors import BadInput
from physics.params import Params
from vision.camera import Pinhole, pose_from_homography, prior_focal
from vision.cut_table import complete, frame_sides
from vision.inner_rail import agrees, fit_inner_rails, measured_aspect
from vision.lens import Lens, estimate

HINT_VISION = (  # the camera's troubleshooting hints (seed §8.2.1), in every vision refusal
    "check the lighting (no glare or deep shadows), remove obstructions (cue, hands) from the "
    "camera's view, and take balls that are in view but off the table out of the picture"
)

SEARCH_SIZE = 640  # px, longer side of the image the cloth is segmented in
HUE_TOLERANCE = 8  # OpenCV hue units (of 180) around the cloth's hue
MIN_SATURATION = 40  # a cloth must be coloured ...
MIN_CHROMA = 8  # ... and not a near-black with a tint: HSV chroma S·V/255 at least this
MIN_TABLE_SHARE = 0.08  # the cloth must cover this share of the picture
REFINE_SAMPLES = 48  # profiles per side for the full-resolution edge refinement
REFINE_REACH = 2.5  # search-image pixels either side of the coarse line
LENS_REACH = 8.0  # ... and for the edge points the lens's distortion is estimated from
CENTRE_SHARE = 0.3  # share of the picture's central tenth in a hue for that hue to be "central"
CURVED_RAIL = 0.004  # rail edge points this far (share of its length) off a line: lens distortion
REGION_SIZE = 320  # px, longer side of the image the cloth's region is grown in
REGION_STEP = 3  # LAB units a neighbouring pixel may differ by and still be the same cloth
REGION_REACH = 24.0  # LAB units (lightness counted half) a region strays from its seed's colour
REGION_SEEDS = 5  # seeds per side of the grid over the central part of the photo
SPLIT_GAP = 3  # px of the region image: regions of one colour this near are one cloth ...
SPLIT_COLOUR = 12.0  # ... where their median colours are this near (LAB, lightness half)
EXPOSURE_TARGET = 0.45  # median HSV value a darker photo is brightened to for growing regions
MIN_REGION = 0.04  # share of the photo a cloth region covers at least
CUSHION_CHROMA = 7.0  # LAB a, b distance from the cloth's of a cushion pixel, at least
LEAK_BORDER = 0.1  # share of the photo's border more that the cushions may cover than the cloth
CLOTH_COLOUR = 14.0  # LAB distance from the cloth's colour of a cloth pixel (rail profiles)
RING_OUTSIDE = 0.8  # share of a region's off-hue part outside the hue part's outline: a rail ring
RING_AREA = 0.5  # a rail ring around a cloth is at most this share of the cloth's area
RING_CORE = 0.6  # ... whose outline covers this share of the region at least (rails are narrow)
QUAD_OVER_REGION = 1.2  # ... and at most this much more than the region (else not its rails)
SAME_SIDE = 0.97  # cosine: hull edges this near in direction are pieces of one side (_quad)
CLOTH_SATURATION = 0.6  # share of the cloth's median HSV saturation a cushion pixel keeps
CLOTH_SATURATION_MAX = 2.5  # ... and at most this many times it (a lit cushion gains some)
HUE_REGION_AGREES = 0.08  # the cloth's hue region must keep the grown region's corners this near
MAX_OUTLINE = 0.97  # an outline covering this share of the photo is the photo, not a table
OUTLINE_REACH = 1.0  # corners at most this many photo sizes outside the photo (tables cut off)
CUT_OUTLINE_REACH = 3.0  # ... where the hidden rail of a table cut by the photo's edge was placed
ASPECT_TOLERANCE = 0.12  # measured/configured table aspect off by more: a warning
ASPECT_ELEVATION = 60.0  # degrees: in lower views the aspect is not judged (the focal length is
# then fitted to the configured shape, vision.camera)
AMBIGUOUS_CAMERA_Y = 0.15  # camera within this share of W of the centre line: use the picture


@dataclass(frozen=True)
class TableView:
    """Where the table is: ``corners`` (4, 2) px of the cloth outline in table order, the
    ``camera`` that saw it, the cloth's ``cloth_lab`` (3,) median colour (OpenCV 8-bit LAB) and
    ``cloth_hue`` (OpenCV hue)."""

    corners: np.ndarray
    camera: Pinhole
    cloth_lab: np.ndarray
    cloth_hue: float
    calibrated: bool
    warnings: tuple[str, ...] = ()
    lens: Lens | None = None  # the radial distortion the rails show (vision.lens), if any
    cut_sides: int = 0  # sides of the outline that are the photo's border (the pose is weaker)
    border_sides: tuple[int, ...] = ()  # which of the final outline's sides (corner i to i + 1,
    # table order) are the photo's border, not a rail seen or placed: the table goes on past them


def outline_points(params: Params) -> np.ndarray:
    """(4, 2) table-frame corners of the cloth outline, in table order."""
    L, W, cw = params.table.length, params.table.width, params.camera.cushion_width
    return np.array([[-cw, -cw], [L + cw, -cw], [L + cw, W + cw], [-cw, W + cw]], float)


def find_table(image_bgr: np.ndarray, params: Params, calibration=None) -> TableView:
    """Locate the table; ``calibration`` (4, 2) corner pixels in table order skips the search."""
    height, width = image_bgr.shape[:2]
    scale = SEARCH_SIZE / max(height, width)
    warnings: list[str] = []
    small = cv2.resize(image_bgr, (round(width * scale), round(height * scale)),
                       interpolation=cv2.INTER_AREA)
    hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
    lens = None
    cut_sides = 0
    completed = False  # a hidden rail placed from the three in view
    if calibration is not None:
        corners = _calibration_corners(calibration, width, height)
        mask = _polygon_mask(small.shape[:2], _to_small(corners, scale))
        hue = _dominant_hue(hsv, mask > 0, strict=False)
    else:
        mask, cloth = _cloth_region(small)
        hue = _dominant_hue(hsv, mask > 0, strict=False)
        if hue >= 0:  # a coloured cloth: the region's pixels of that hue, where they make a
            # better table than the whole region (which may have crept over a rail of like colour)
            mask = _without_ring(mask, _largest_filled(mask & _hue_near(hsv, hue), mask))
        quad = _quad(mask)
        if hue >= 0:
            mask, quad = _hue_region(hsv, hue, mask, quad)
        # the rails are the hull's edges: a ball on a cushion, a pocket's bevel or a hand on the
        # rail makes a notch in the cloth's outline, which a line fitted to the outline follows
        lines = [(quad[i], (quad[(i + 1) % 4] - quad[i]) / np.linalg.norm(
            quad[(i + 1) % 4] - quad[i])) for i in range(4)]
        coarse = np.array([_intersect(lines[i - 1], lines[i]) for i in range(4)])
        _check_outline(coarse, small.shape[1], small.shape[0])
        cut_sides = len(frame_sides(coarse, small.shape[1], small.shape[0]))
        # the lens: edge points on wider profiles (a bowed rail strays from its chord)
        rails = [np.array(_edge_points(image_bgr, lines[i], (coarse[i], coarse[(i + 1) % 4]),
                                       coarse.mean(axis=0), scale, cloth, hue, LENS_REACH)[0])
                 for i in range(4)]
        lens, _ = estimate(rails, width, height)
        lines = [_refine_side(image_bgr, lines[i], (coarse[i], coarse[(i + 1) % 4]),
                              coarse.mean(axis=0), scale, cloth, warnings, hue)
                 for i in range(4)]
        lines, completed = _complete_cut_side(lines, coarse, small.shape, scale, params, width,
                                              height, warnings)
        corners = _to_full(np.array([_intersect(lines[i - 1], lines[i]) for i in range(4)]), scale)
        _check_outline(corners, width, height, CUT_OUTLINE_REACH if completed else OUTLINE_REACH)
        corners = _order(corners, params, width, height)
    lab = cv2.cvtColor(small, cv2.COLOR_BGR2LAB)
    cloth_pixels = lab[(mask > 0) & _near_colour(lab, np.median(lab[mask > 0], axis=0))]
    if len(cloth_pixels) < 50:
        raise BadInput("no table cloth found in the photo", hint=HINT_VISION, code="no_table")
    cam = _camera(corners, params, width, height)
    if cam.centre[2] <= 0:
        raise BadInput(
            "the table corners do not make sense as a view from above",
            hint="check the calibration corners are in table order; " + HINT_VISION,
            code="no_table",
        )
    border = () if calibration is not None else tuple(
        frame_sides(_to_small(corners, scale), small.shape[1], small.shape[0]))
    if border:  # the outline's length there is the photo's, not the table's: no aspect to judge
        warnings.append(f"the photo's edge cuts the table ({len(border)} sides of its outline "
                        "are the photo's border, not rails): where along the rails in view the "
                        "table ends is not seen, so the balls' positions along them are not "
                        "measured; photograph the whole table")
    else:
        if calibration is None and not completed:
            corners, cam = _inner_rails(image_bgr, corners, cam, params, warnings)
        warnings += aspect_warnings(corners, params, width, height, cam)
    return TableView(corners, cam, np.median(cloth_pixels, axis=0), hue, calibration is not None,
                     tuple(warnings), lens, cut_sides, border)


def _complete_cut_side(lines, coarse, shape, scale, params: Params, width, height,
                       warnings: list) -> tuple[list, bool]:
    """(``lines`` (search-image px) with a side that is the photo's border, not a rail, replaced
    by the hidden rail placed from the three in view (:mod:`vision.cut_table`), whether one was:
    not where the outline would then reach past ``CUT_OUTLINE_REACH``)."""
    cut = frame_sides(coarse, shape[1], shape[0])
    if len(cut) != 1:
        return lines, False
    k = cut[0]
    full = [(_to_full(p, scale), d) for p, d in lines]
    ends = _to_full(np.array([coarse[k], coarse[(k + 1) % 4]]), scale)
    outline = outline_points(params)
    sides = (float(outline[1, 0] - outline[0, 0]), float(outline[3, 1] - outline[0, 1]))
    f0 = prior_focal(params.camera.focal_ratio, width, height)
    centre = np.array([(width - 1) / 2, (height - 1) / 2])
    hidden = complete(full, k, f0, centre, sides, ends)
    if hidden is None:
        return lines, False
    out = list(lines)
    out[k] = (_to_small(hidden[0], scale), hidden[1])
    try:  # placed absurdly far (rails in view nearly parallel in the picture put its vanishing
        # point anywhere): the border side is kept instead
        _check_outline(_to_full(np.array([_intersect(out[i - 1], out[i]) for i in range(4)]),
                                scale), width, height, CUT_OUTLINE_REACH)
    except BadInput:
        return lines, False
    warnings.append("the photo's edge cuts the table: its hidden rail was placed from the three "
                    "in view and a phone's usual focal length; photograph the whole table for "
                    "the best accuracy")
    return out, True


def _calibration_corners(calibration, width, height) -> np.ndarray:
    if isinstance(calibration, dict):
        calibration = calibration.get("corners")
    try:
        corners = np.asarray(calibration, float).reshape(4, 2)
    except (TypeError, ValueError):
        raise BadInput(
            "calibration must be four corner pixels [[u, v] × 4]",
            hint="click the four cloth-outline corners in table order",
            code="bad_calibration",
        ) from None
    if not np.isfinite(corners).all():
        raise BadInput("calibration corners must be finite", hint="recalibrate",
                       code="bad_calibration")
    return corners


def _dominant_hue(hsv: np.ndarray, where, strict: bool = True) -> float:
    """The commonest hue of the coloured pixels ``where``; a grey or black cloth (``strict``
    False) has none, and gets -1."""
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    ok = _coloured(s, v)
    if where is not None:
        ok &= where
    if not strict and ok.sum() < 0.2 * max(int(np.sum(where)), 1):
        return -1.0
    if ok.sum() < 0.02 * ok.size:
        raise BadInput("no coloured table cloth found in the photo", hint=HINT_VISION,
                       code="no_table")
    hist = np.bincount(h[ok].ravel(), minlength=180)[:180].astype(float)
    kernel = np.ones(2 * 5 + 1)
    smooth = np.convolve(np.concatenate([hist[-5:], hist, hist[:5]]), kernel, "valid")
    return float(np.argmax(smooth))


def _cloth(hsv: np.ndarray):
    """The cloth's hue and filled region: of the strongest hue peaks, the one whose largest
    region is biggest, weighted by its saturation and brightness (wooden rails and a dark
    apron can cover as much of a photo as the cloth), preferring a region over the centre."""
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    ok = _coloured(s, v)
    if ok.sum() < 0.02 * ok.size:
        raise BadInput("no coloured table cloth found in the photo", hint=HINT_VISION,
                       code="no_table")
    hist = np.bincount(h[ok].ravel(), minlength=180)[:180].astype(float)
    smooth = np.convolve(np.concatenate([hist[-5:], hist, hist[:5]]), np.ones(11), "valid")
    peaks = []
    work = smooth.copy()
    for _ in range(3):
        k = int(np.argmax(work))
        if work[k] <= 0.05 * smooth.max():
            break
        peaks.append(k)
        for d in range(-2 * HUE_TOLERANCE, 2 * HUE_TOLERANCE + 1):
            work[(k + d) % 180] = 0
    best = None
    centre = (hsv.shape[0] // 2, hsv.shape[1] // 2)
    reach = (max(1, hsv.shape[0] // 20), max(1, hsv.shape[1] // 20))
    for hue in peaks:
        try:
            mask, raw = _cloth_mask(hsv, float(hue))
        except BadInput:
            continue
        sel = raw > 0
        # over the centre: the hue's own pixels there, not its filled outline (a rail and an
        # apron around the cloth, filled, cover the centre too)
        near = raw[centre[0] - reach[0]:centre[0] + reach[0] + 1,
                   centre[1] - reach[1]:centre[1] + reach[1] + 1]
        central = mask[centre] and near.mean() >= CENTRE_SHARE
        score = sel.sum() * s[sel].mean() * v[sel].mean() * (2.0 if central else 1.0)
        if best is None or score > best[0]:
            best = (score, float(hue), mask)
    if best is None:
        raise BadInput("no table cloth found in the photo", hint=HINT_VISION, code="no_table")
    return best[1], best[2]


def _cloth_region(small_bgr: np.ndarray):
    """(filled cloth mask at the search size, the cloth's LAB colour (3,)): of the regions grown
    from a grid of seeds over the middle of the photo (neighbouring pixels of nearly the same
    colour, so uneven light is followed but a rail is not crossed), the most table-like — large,
    four-sided (close to the quadrilateral of its hull), whole (not a ring: the rails around the
    cloth), with ball-sized holes in it (balls), and not spread along the photo's border (a
    floor, a wall). Any cloth colour, grey and black too.
    """
    h, w = small_bgr.shape[:2]
    k = REGION_SIZE / max(h, w)
    tiny = cv2.resize(small_bgr, (max(1, round(w * k)), max(1, round(h * k))),
                      interpolation=cv2.INTER_AREA)
    seen = cv2.cvtColor(cv2.bilateralFilter(tiny, 7, 30, 5), cv2.COLOR_BGR2LAB)
    # grown in a dark photo brightened: LAB distances shrink in the dark, where a dim cloth and
    # its black rails differ by a few units
    lab = cv2.cvtColor(cv2.bilateralFilter(_brightened(tiny), 7, 30, 5), cv2.COLOR_BGR2LAB)
    H, W = lab.shape[:2]
    taken = np.zeros((H, W), bool)
    best = None
    regions: list[np.ndarray] = []
    for fy in np.linspace(0.2, 0.8, REGION_SEEDS):
        for fx in np.linspace(0.2, 0.8, REGION_SEEDS):
            x, y = int(fx * W), int(fy * H)
            if taken[y, x]:
                continue
            # neighbours of nearly the same colour (light varies slowly over the cloth), but
            # never far from the seed's own colour (a slow gradient is no licence to leak)
            d = lab.astype(np.float32) - lab[y, x].astype(np.float32)
            d[..., 0] *= 0.5
            grown = np.zeros((H + 2, W + 2), np.uint8)
            grown[1:-1, 1:-1] = np.linalg.norm(d, axis=-1) > REGION_REACH
            step = (REGION_STEP,) * 3
            cv2.floodFill(lab.copy(), grown, (x, y), 0, step, step,
                          4 | cv2.FLOODFILL_MASK_ONLY | (255 << 8))
            raw = grown[1:-1, 1:-1] == 255
            taken |= raw
            if raw.mean() < MIN_REGION:
                continue
            regions.append(raw)
            score, filled = _table_likeness(raw)
            if best is None or score > best[0]:
                best = (score, filled, raw)
    for raw in _rejoined(regions, lab):  # a cloth a cue stick cut in two is one cloth
        score, filled = _table_likeness(raw)
        if score > best[0]:
            best = (score, filled, raw)
    if best is None:
        raise BadInput("no table cloth found in the photo", hint=HINT_VISION, code="no_table")
    _, filled, raw = best
    filled = _with_cushions(lab, filled, np.median(lab[raw], axis=0))
    mask = cv2.resize(filled, (w, h), interpolation=cv2.INTER_NEAREST)
    return mask, np.median(seen[raw], axis=0)


def _rejoined(regions: list[np.ndarray], lab: np.ndarray) -> list[np.ndarray]:
    """Unions of grown regions of nearly one colour that a thin line parts (a cue stick lying
    across the cloth, its shadow): regions within ``SPLIT_COLOUR`` of each other's median
    colour (lightness counted half) that touch once widened by ``SPLIT_GAP`` px."""
    n = len(regions)
    if n < 2:
        return []
    colours = [np.median(lab[r], axis=0).astype(np.float32) * [0.5, 1, 1] for r in regions]
    kernel = np.ones((2 * SPLIT_GAP + 1,) * 2, np.uint8)
    wide = [cv2.dilate(r.astype(np.uint8), kernel) > 0 for r in regions]
    group = list(range(n))

    def root(i):
        while group[i] != i:
            i = group[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if (np.linalg.norm(colours[i] - colours[j]) < SPLIT_COLOUR
                    and (wide[i] & regions[j]).any()):
                group[root(j)] = root(i)
    out = []
    for g in {root(i) for i in range(n)}:
        members = [regions[i] for i in range(n) if root(i) == g]
        if len(members) > 1:
            out.append(np.logical_or.reduce(members))
    return out


def _brightened(bgr: np.ndarray) -> np.ndarray:
    """A dark photo made brighter by a gamma that takes its median HSV value to
    ``EXPOSURE_TARGET``; a photo as bright or brighter unchanged."""
    value = float(np.median(bgr.max(axis=2))) / 255
    if value >= EXPOSURE_TARGET or value <= 0:
        return bgr
    gamma = math.log(EXPOSURE_TARGET) / math.log(value)
    table = np.clip(255 * (np.arange(256) / 255) ** gamma, 0, 255).astype(np.uint8)
    return cv2.LUT(bgr, table)


def _with_cushions(lab: np.ndarray, filled: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """The cloth region grown over the cushions: the cloth covers them too, in the same colour
    but lit differently (a cushion's slope), so pixels of the cloth's chroma at any lightness
    joined to the region. The outline the rails are fitted to is where the cushions end."""
    ab = lab[..., 1:].astype(np.float32) - colour[1:].astype(np.float32)
    inside = np.linalg.norm(ab[filled > 0], axis=-1)
    tol = max(CUSHION_CHROMA, 2.5 * float(np.percentile(inside, 75)))
    light = lab[..., 0].astype(np.float32)
    like = (np.linalg.norm(ab, axis=-1) < tol) & (light > 0.35 * colour[0]) & (
        light < 1.8 * colour[0] + 25)
    like = cv2.morphologyEx(like.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels = cv2.connectedComponents(like | filled, connectivity=4)
    keep = np.unique(labels[filled > 0])
    grown = np.isin(labels, keep[keep > 0]).astype(np.uint8)
    contours, _ = cv2.findContours(grown, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = np.zeros_like(grown)
    cv2.drawContours(out, [max(contours, key=cv2.contourArea)], -1, 1, thickness=cv2.FILLED)
    # a leak (into a floor of the cloth's colour) is no table: keep the growth only where it
    # stays close to the cloth's own quadrilateral
    if out.sum() > 1.6 * filled.sum() or _border_share(out) > _border_share(filled) + LEAK_BORDER:
        return filled
    return out


def _border_share(mask: np.ndarray) -> float:
    """Share of the photo's border pixels that ``mask`` covers."""
    return float(mask[0].mean() + mask[-1].mean() + mask[:, 0].mean() + mask[:, -1].mean()) / 4


def _table_likeness(raw: np.ndarray):
    """(score, filled region) of a grown region: how much it looks like a table's cloth."""
    region = cv2.morphologyEx(raw.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    contours, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outer = max(contours, key=cv2.contourArea)
    filled = np.zeros_like(region)
    cv2.drawContours(filled, [outer], -1, 1, thickness=cv2.FILLED)
    try:
        quad = _quad(filled)
    except BadInput:
        return 0.0, filled
    q = np.zeros_like(filled)
    cv2.fillPoly(q, [np.round(quad).astype(np.int32)], 1)
    iou = float((q & filled).sum()) / max(float((q | filled).sum()), 1.0)
    border = _border_share(filled)
    holes = (filled > 0) & ~raw
    n, _, stats, _ = cv2.connectedComponentsWithStats(holes.astype(np.uint8), connectivity=4)
    area = stats[1:, cv2.CC_STAT_AREA]
    sizes = (area >= 4) & (area <= 0.01 * filled.size)
    squareish = np.abs(np.log((stats[1:, cv2.CC_STAT_WIDTH] + 1)
                              / (stats[1:, cv2.CC_STAT_HEIGHT] + 1))) < 0.7
    balls = int((sizes & squareish).sum())
    solid = float(raw.sum()) / max(float(filled.sum()), 1.0)  # a rail around the cloth: a ring
    score = (math.sqrt(filled.mean()) * iou**4 * (1 - border) ** 2 * solid**2
             * (1 + min(balls, 6) / 6))
    return score, filled


def _without_ring(region: np.ndarray, core: np.ndarray) -> np.ndarray:
    """``core`` where the rest of ``region`` is a ring around it (a rail the region crept over),
    else ``region``."""
    rest = (region > 0) & (core == 0)
    if not 0.05 * region.sum() <= rest.sum() <= RING_AREA * core.sum():
        return region  # nothing crept over, or too much to be a rail (the cloth's own shade)
    try:
        quad = _quad(core)
    except BadInput:
        return region
    inside = np.zeros_like(core)
    cv2.fillPoly(inside, [np.round(quad).astype(np.int32)], 1)
    outside = float((rest & (inside == 0)).sum()) / float(rest.sum())
    area = abs(cv2.contourArea(quad.astype(np.float32)))
    # a core whose four longest edges are not its rails (a cloth of little colour, its hue's
    # pixels patchy) has corners far out: its quadrilateral exceeds the whole region
    big = RING_CORE * float(region.sum()) <= area <= QUAD_OVER_REGION * float(region.sum())
    return core if outside >= RING_OUTSIDE and big else region


def _largest_filled(part: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """The largest connected piece of ``part``, holes filled; ``fallback`` if it is tiny."""
    part = cv2.morphologyEx(part.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(part, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return fallback
    out = np.zeros_like(part)
    cv2.drawContours(out, [max(contours, key=cv2.contourArea)], -1, 1, thickness=cv2.FILLED)
    return out if out.sum() >= 0.5 * fallback.sum() else fallback


def _hue_region(hsv: np.ndarray, hue: float, region: np.ndarray, quad: np.ndarray):
    """A coloured cloth: (mask, quadrilateral) of the pixels of its hue joined to the grown
    ``region`` (the cushions are the cloth's hue at any lightness), where that stays the table
    whose quadrilateral is ``quad`` (not a room of that hue); else ``region``, ``quad``."""
    like = cv2.morphologyEx(_cloth_hued(hsv, hue, region > 0).astype(np.uint8), cv2.MORPH_OPEN,
                            np.ones((3, 3), np.uint8))
    n, labels = cv2.connectedComponents(like, connectivity=8)
    ids, counts = np.unique(labels[(region > 0) & (like > 0)], return_counts=True)
    if len(ids) == 0 or counts.sum() < 0.5 * region.sum():
        return region, quad
    part = (labels == ids[np.argmax(counts)]).astype(np.uint8)
    contours, _ = cv2.findContours(part, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(part)
    cv2.drawContours(filled, [max(contours, key=cv2.contourArea)], -1, 1, thickness=cv2.FILLED)
    overlap = float((filled & region).sum()) / max(float(region.sum()), 1.0)
    if filled.sum() > 1.5 * region.sum() or overlap < 0.9:
        return region, quad
    try:
        wider = _quad(filled)
    except BadInput:
        return region, quad
    diag = float(np.linalg.norm(quad[2] - quad[0]))
    moved = min(np.linalg.norm(np.roll(wider, -k, axis=0) - quad, axis=1).max() for k in range(4))
    if moved > HUE_REGION_AGREES * diag:
        return region, quad
    return filled, wider


def _near_colour(lab: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """Pixels within CLOTH_COLOUR of ``colour`` (LAB, lightness counted half: shading)."""
    d = lab.astype(np.float32) - np.asarray(colour, np.float32)
    d[..., 0] *= 0.5
    return np.linalg.norm(d, axis=-1) < CLOTH_COLOUR


def _check_outline(corners: np.ndarray, width: int, height: int,
                   reach: float = OUTLINE_REACH) -> None:
    """Refuse an outline that is the photo itself, or is no table at all."""
    area = abs(cv2.contourArea(np.asarray(corners, np.float32)))
    far = (corners < -reach * np.array([width, height])).any() or (
        corners > (1 + reach) * np.array([width, height])).any()
    if area >= MAX_OUTLINE * width * height or far or not cv2.isContourConvex(
            np.round(corners).astype(np.int32).reshape(-1, 1, 2)):
        raise BadInput(
            "no table outline found in the photo (what was found is not a table's four rails)",
            hint="photograph the table from higher up, with all four rails in view and the "
            "cloth filling most of the picture; " + HINT_VISION,
            code="no_table",
        )


def _configured_aspect(params: Params) -> float:
    """The configured table's cloth outline, ``(L + 2cw) / (W + 2cw)``."""
    outline = outline_points(params)
    return float((outline[1, 0] - outline[0, 0]) / (outline[3, 1] - outline[0, 1]))


def _camera(corners: np.ndarray, params: Params, width: int, height: int) -> Pinhole:
    """The camera that sees the configured table's outline at ``corners`` (table order)."""
    H = cv2.getPerspectiveTransform(
        outline_points(params).astype(np.float32), np.asarray(corners, np.float32))
    f0 = prior_focal(params.camera.focal_ratio, width, height)
    return pose_from_homography(H, width, height, f0, plane_z=params.camera.cushion_height)


def _inner_rails(image_bgr: np.ndarray, corners: np.ndarray, cam: Pinhole, params: Params,
                 warnings: list) -> tuple[np.ndarray, Pinhole]:
    """(corners, camera): ``corners`` (full px, table order) and ``cam``, the camera that sees
    them, or, where their shape is not the configured table's and moving sides to straight
    edges beside them gives it (a rail of the cloth's colour the region ran over, a cushion lit
    unlike the cloth: :mod:`vision.inner_rail`), those moved corners and their camera, with a
    warning."""
    height, width = image_bgr.shape[:2]
    configured = _configured_aspect(params)
    if cam.elevation_deg < ASPECT_ELEVATION or agrees(
            measured_aspect(corners, cam.K), configured, ASPECT_TOLERANCE):
        return corners, cam
    outline = outline_points(params)
    across = (float(outline[3, 1] - outline[0, 1]), float(outline[1, 0] - outline[0, 0]))
    fit = fit_inner_rails(image_bgr, corners, cam.K, configured, ASPECT_TOLERANCE, across,
                          params.camera.cushion_width, params.camera.rail_width)
    if fit is None:
        return corners, cam
    moved, sides = fit
    try:
        _check_outline(moved, width, height)
    except BadInput:
        return corners, cam
    moved = _order(moved, params, width, height)
    moved_cam = _camera(moved, params, width, height)
    if moved_cam.centre[2] <= 0:
        return corners, cam
    warnings.append(f"the cloth's outline was not the configured table's shape: {len(sides)} of "
                    "its sides were moved to the straight edges beside them where it is (a rail "
                    "that takes the cloth's colour under a coloured light, a cushion lit unlike "
                    "the cloth); check table.length and table.width if the table looks wrong")
    return moved, moved_cam


def aspect_warnings(corners, params: Params, width: int, height: int, cam: Pinhole) -> list[str]:
    """A warning where the photo's table is not the configured one's shape: the outline's aspect
    measured through the camera (the table's plane made metric with the camera's focal length)
    against ``(L + 2cw) / (W + 2cw)``. Not judged in low views (the focal length is then fitted
    to the configured shape)."""
    if cam.elevation_deg < ASPECT_ELEVATION:
        return []
    measured = measured_aspect(corners, cam.K)
    configured = _configured_aspect(params)
    if agrees(measured, configured, ASPECT_TOLERANCE):
        return []
    return [f"the table in the photo is {measured:.2f}:1, the configured one "
            f"({params.table.length:.3f} × {params.table.width:.3f} m) is {configured:.2f}:1 "
            "(cloth outline): set table.length and table.width (or a size preset, "
            "vision.table_sizes) to your table's playing area"]


def _cloth_hued(hsv: np.ndarray, hue: float, where: np.ndarray) -> np.ndarray:
    """Pixels of the cloth's ``hue`` that are also nearly as saturated as the cloth ``where``
    (its grown region): a cushion keeps the cloth's saturation at any lightness (HSV saturation
    is a ratio), a rail tinted by a coloured light or the cloth's reflection takes its hue but
    little of its saturation, a wooden rail round a tan cloth its hue and more."""
    near = _hue_near(hsv, hue)
    s = hsv[..., 1]
    inside = s[near & where]
    if len(inside) == 0:
        return near
    median = float(np.median(inside))
    return near & (s >= CLOTH_SATURATION * median) & (s <= CLOTH_SATURATION_MAX * median)


def _hue_near(hsv: np.ndarray, hue: float) -> np.ndarray:
    d = np.abs(hsv[..., 0].astype(np.int16) - int(round(hue)))
    d = np.minimum(d, 180 - d)
    return (d <= HUE_TOLERANCE) & _coloured(hsv[..., 1], hsv[..., 2])


def _coloured(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    return (s >= MIN_SATURATION) & (v >= 35) & (s.astype(np.int32) * v >= MIN_CHROMA * 255)


def _cloth_mask(hsv: np.ndarray, hue: float) -> np.ndarray:
    mask = _hue_near(hsv, hue).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n < 2:
        raise BadInput("no table cloth found in the photo", hint=HINT_VISION, code="no_table")
    biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[biggest, cv2.CC_STAT_AREA] < MIN_TABLE_SHARE * mask.size:
        raise BadInput(
            "the cloth covers too little of the photo to be a table",
            hint="frame the whole table, filling most of the picture; " + HINT_VISION,
            code="no_table",
        )
    region = (labels == biggest).astype(np.uint8)
    contours, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(region)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    return filled, region


def _polygon_mask(shape, corners) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    cv2.fillPoly(mask, [np.round(corners).astype(np.int32)], 1)
    return mask


def _quad(mask: np.ndarray) -> np.ndarray:
    """Four corners from the outline's convex hull: its four longest edges in distinct
    directions are the rails (pockets only bevel the corners), intersected."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    hull = cv2.convexHull(max(contours, key=cv2.contourArea))
    poly = cv2.approxPolyDP(hull, 0.004 * cv2.arcLength(hull, True), True).reshape(-1, 2)
    poly = poly.astype(float)
    edges = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        edges.append((np.linalg.norm(b - a), i, a, b))
    edges.sort(key=lambda e: -e[0])
    chosen = []
    for length, i, a, b in edges:
        d = (b - a) / length
        # a rail the hull bends into two edges (a lens, a cushion's shade): edges run one way
        # round a convex hull, so two of nearly one direction are one side; the opposite rail
        # runs the other way (no test of their offset, which a bend makes fail)
        same_line = [d @ c[4] > SAME_SIDE for c in chosen]
        if not any(same_line):
            chosen.append((length, i, a, b, d))
        if len(chosen) == 4:
            break
    if len(chosen) < 4:
        raise BadInput("the cloth's outline is not a four-sided table", hint=HINT_VISION,
                       code="no_table")
    chosen.sort(key=lambda c: c[1])  # hull order
    lines = [(c[2], c[4]) for c in chosen]
    return np.array([_intersect(lines[i - 1], lines[i]) for i in range(4)])


def _refine_side(image_bgr, line, ends, centre, scale: float, cloth: np.ndarray,
                 warnings: list | None = None, hue: float = -1.0):
    """The same rail line, located at full resolution from cloth/rail edge profiles taken
    between the coarse corners ``ends`` (search-image px); outlying profiles (pockets, balls on
    the cushion, a cue) are dropped before the final fit."""
    found, length = _edge_points(image_bgr, line, ends, centre, scale, cloth, hue, REFINE_REACH)
    if len(found) < 8:
        return line
    pts = np.array(found, np.float32)
    for _ in range(3):
        vx, vy, x0, y0 = cv2.fitLine(pts, cv2.DIST_HUBER, 0, 0.01, 0.01)
        n = np.array([-vy[0], vx[0]])
        resid = np.abs((pts - [x0[0], y0[0]]) @ n)
        keep = resid < max(0.6, 2.5 * np.median(resid))
        if keep.all() or keep.sum() < 8:
            break
        pts = pts[keep]
    bow = float(np.percentile(resid, 90)) / length
    if warnings is not None and bow > CURVED_RAIL and len(pts) >= 12:
        warnings.append(f"a rail looks curved ({bow:.1%} of its length off a straight line): "
                        "a wide-angle lens? Use the phone's main camera, or calibrate the lens")
    return _to_small(np.array([x0[0], y0[0]]), scale), np.array([vx[0], vy[0]])


def _edge_points(image_bgr, line, ends, centre, scale: float, cloth: np.ndarray, hue: float,
                 reach: float) -> tuple[list, float]:
    """(full-image points where the cloth meets the rail, found on profiles across the line
    ``reach`` search-image px either side, between ``ends``; the rail's length, full px)."""
    _, direction = line
    normal = np.array([-direction[1], direction[0]])
    a, b = _to_full(ends[0], scale), _to_full(ends[1], scale)
    d0 = (b - a) / np.linalg.norm(b - a)
    if (_to_full(centre, scale) - a) @ normal > 0:
        normal = -normal  # point from the cloth outwards
    length = np.linalg.norm(b - a)
    samples = np.linspace(0.06 * length, 0.94 * length, REFINE_SAMPLES)
    reach = reach / scale
    steps = np.linspace(-reach, reach, max(9, int(2 * reach) + 1))
    grid = (a + samples[:, None] * d0)[:, None, :] + steps[None, :, None] * normal
    maps = grid.astype(np.float32)
    prof = cv2.remap(image_bgr, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)
    if hue >= 0:  # a coloured cloth: its hue, at any lightness (a cushion's lit slope)
        is_cloth = _hue_near(cv2.cvtColor(prof, cv2.COLOR_BGR2HSV), hue)
    else:
        is_cloth = _near_colour(cv2.cvtColor(prof, cv2.COLOR_BGR2LAB), cloth)
    colour = prof.astype(np.float32)
    found = []
    for i in range(len(samples)):
        # the cloth must be inside and absent outside; then locate the edge on the colour
        # projected onto (inside - outside), which is linear in the mixing of the two
        if not (is_cloth[i, :3].all() and not is_cloth[i, -3:].any()):
            continue
        inside, outside = colour[i, :3].mean(axis=0), colour[i, -3:].mean(axis=0)
        span = inside - outside
        if span @ span < 100:
            continue
        c = (colour[i] - outside) @ span / (span @ span)
        above = c > 0.5
        cross = np.flatnonzero(above[:-1] & ~above[1:])
        if len(cross) != 1:
            continue
        k = cross[0]
        frac = (c[k] - 0.5) / (c[k] - c[k + 1] + 1e-9)
        off = steps[k] + frac * (steps[k + 1] - steps[k])
        found.append(a + samples[i] * d0 + off * normal)
    return found, length


def _to_full(p, scale: float):
    """Search-image pixel → full-image pixel (pixel centres, as cv2.resize maps them)."""
    return (np.asarray(p, float) + 0.5) / scale - 0.5


def _to_small(p, scale: float):
    return (np.asarray(p, float) + 0.5) * scale - 0.5


def _span_in_image(p, d, w, h):
    ts = []
    for axis, size in ((0, w), (1, h)):
        if abs(d[axis]) < 1e-9:
            if not 0 <= p[axis] <= size - 1:
                return None
            continue
        a, b = (0 - p[axis]) / d[axis], (size - 1 - p[axis]) / d[axis]
        ts.append((min(a, b), max(a, b)))
    lo = max(t[0] for t in ts)
    hi = min(t[1] for t in ts)
    return (lo, hi) if hi > lo else None


def _intersect(l1, l2) -> np.ndarray:
    (p1, d1), (p2, d2) = l1, l2
    A = np.column_stack([d1, -d2])
    if abs(np.linalg.det(A)) < 1e-9:
        raise BadInput("the table's rails look parallel", hint=HINT_VISION, code="no_table")
    s = np.linalg.solve(A, p2 - p1)
    return p1 + s[0] * d1


def _order(corners: np.ndarray, params: Params, width: int, height: int) -> np.ndarray:
    """The corners in table order: clockwise in the picture (un-mirrored top view), long side
    0→1 chosen by the rectangle's consistency with a camera, origin by the convention above."""
    area = 0.5 * np.sum(corners[:, 0] * np.roll(corners[:, 1], -1)
                        - np.roll(corners[:, 0], -1) * corners[:, 1])
    if area > 0:
        corners = corners[::-1]
    table = outline_points(params).astype(np.float32)
    f0 = prior_focal(params.camera.focal_ratio, width, height)
    costs = []
    for k in (0, 1):
        c = np.roll(corners, -k, axis=0)
        costs.append(_rectangle_cost(cv2.getPerspectiveTransform(table, c.astype(np.float32)),
                                     width, height, f0))
    k = int(np.argmin(costs))
    W = params.table.width
    candidates = []
    for kk in (k, k + 2):
        c = np.roll(corners, -kk, axis=0)
        H = cv2.getPerspectiveTransform(table, c.astype(np.float32))
        cam = pose_from_homography(H, width, height, f0, params.camera.cushion_height)
        v = c[:, 1]
        lower = (v[0] + v[1] - v[2] - v[3]) / 2 + 0.25 * (v[3] + v[0] - v[1] - v[2])
        candidates.append((cam.centre[1] - W / 2, lower, c))
    (y0, low0, c0), (_, low1, c1) = candidates
    if abs(y0) > AMBIGUOUS_CAMERA_Y * W:
        return c0 if y0 < 0 else c1
    return c0 if low0 >= low1 else c1


def _rectangle_cost(H, width, height, f0) -> float:
    from vision.camera import estimate_focal

    c = np.array([(width - 1) / 2, (height - 1) / 2])
    T = np.array([[1, 0, -c[0]], [0, 1, -c[1]], [0, 0, 1.0]])
    Hc = T @ H
    Hc = Hc / np.linalg.norm(Hc[:, :2])
    f = estimate_focal(Hc)
    f = f0 if f is None else float(np.clip(f, 0.55 * f0, 1.8 * f0))
    M = np.diag([1 / f, 1 / f, 1.0]) @ Hc
    m1, m2 = M[:, 0], M[:, 1]
    n1, n2 = np.linalg.norm(m1), np.linalg.norm(m2)
    return abs(m1 @ m2) / (n1 * n2) + abs(np.log(n1 / n2))
