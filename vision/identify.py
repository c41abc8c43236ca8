"""Ball identification (seed §5.2.1): which detected ball is which number.

Each ball's visible pixels (those not hidden by a ball in front) are sampled from the photo,
white-balanced against the white parts of the balls (the cue ball, stripe bands, number discs),
and reduced to features: the share of white pixels (cue ≈ 1, stripes 0.3–0.85, solids
≲ 0.25), the white share of the sampled disc's rim (a stripe's caps always reach it; a solid's
number disc, which can whiten a quarter of the ball when it faces the camera, reaches it only
foreshortened), the median LAB colour of the rest and, in photos, the *stripe evidence*: which
sphere model explains the ball's white pixels better, a stripe's two white caps or a solid's one
number disc, each tried in every orientation (:func:`vision.image_space.stripe_evidence`, the
model the broadcast frames are read with). A white share and a rim cannot tell a stripe seen
from its pole (a white middle, a coloured rim) from a solid showing its number disc; the models
can (the cap is wider than the disc and round, the band keeps its colour). The cost of calling
ball *i* number *n* combines the colour distance to the archetype of ``n``'s colour and how well
the white pattern fits ``n``'s kind (the stripe evidence where measured, else the rim's white
share, else the white share); every number is used at most once: the cue and the eight,
told by colour alone, first where one ball is clearly each (:func:`identify`), the rest by an
optimal assignment (Hungarian, not greedy).

Archetypes are data (:mod:`vision.archetypes`), re-calibratable from one photo of a known
layout with :func:`calibrate_archetypes`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from vision.archetypes import ARCHETYPES
from vision.balls import BallFit

SAMPLE_SHRINK = 0.85  # sample inside this fraction of the outline (edges mix with the cloth)
MAX_SAMPLES = 1500  # pixels per ball
RIM_FROM = 0.7  # the rim: sampled pixels at least this share of the sampled radius out
WHITE_SATURATION = 65  # HSV saturation below which a bright pixel is white
VIVID_SATURATION = 90  # HSV saturation of the pixels a ball's colour is read from
BLACK_PERCENTILE = 1.0  # percent: the darkest ball pixels, the photo's black level ...
VEIL_FLOOR = 50.0  # ... which in a clear photo lies under this (8-bit, each channel: 0-48 in
# the tuned photos and the renders, the cloth's reflection included)
WHITE_TARGET = 215.0  # 8-bit level the lit white of the balls is scaled to
CAST_BRIGHTEST = 10  # percent: the brightest ball pixels, white parts under any light ...
CAST_GREYISH = 0.3  # ... of which fewer greyish than this share: a coloured light (a cast)
PURE_PERCENTILE = 60  # the colour is the median of the pixels above this chroma percentile
WHITE_LEVEL = 0.3  # ... and brightness above this share of the white reference
CUE_WHITE = 0.88  # white share of the cue ball, at least
SOLID_WHITE = 0.27  # stripe evidence (rim white share, else the white share) of a solid, at most
STRIPE_WHITE = (0.33, 0.9)  # stripe evidence of a stripe at least; white share at most
COLOUR_SCALE = 14.0  # LAB units of chroma that cost 1 (the cue ball's greyness)
CHROMA_SCALE = 0.05  # (r, g) chromaticity difference that costs 1
AB_SCALE = 20.0  # LAB (a, b) difference from an archetype's that costs 1 (hue and chroma)
LIGHTNESS_SCALE = 40.0  # LAB L difference that costs 1 (shading varies it)
EIGHT_WHITE = 0.45  # the eight's white share (its number disc and highlights), at most
EIGHT_LIGHTNESS = 25.0  # LAB L above the black archetype's that costs the eight 1
EIGHT_CHROMA = 22.0  # LAB chroma that costs the eight 1 (the cloth's tint mirrored in it)
STRIPE_SCALE = 0.03  # stripe evidence (mean squared residual per pixel) on the wrong side that
# costs 1: solids lie below 0 and stripes above, 0.1-0.2 apart (the two models' fits)
RIM_SCALE = 0.04  # with the stripe evidence, the rim's white share counts as much as without
MODEL_BLUR = 0.12  # blur of the sphere models, in ball radii: a photo's balls of 10-80 px are
# sharper than broadcast video's (whose setting is vision.image_space.MODEL_BLUR)
UNIDENTIFIABLE_COST = 40.0  # a ball whose best number costs more is numbered with a warning
# An English pool set: plain (no white) red and yellow balls make most of the object balls.
PLAIN_WHITE = 0.12  # white share under which a ball shows no number disc nor stripe
ENGLISH_MIN_PLAIN = 5  # at least this many plain reds and yellows ...
ENGLISH_SHARE = 0.7  # ... making at least this share of the balls that are neither cue nor black


@dataclass(frozen=True)
class BallLook:
    """What a ball looks like: ``white`` share (0-1), ``lab`` (3,) median colour of the
    non-white pixels, ``pixels`` sampled, ``rim`` the white share of its outer ring (where a
    stripe's white caps always reach, and a solid's number disc only when foreshortened)."""

    white: float
    lab: np.ndarray
    pixels: int
    rg: np.ndarray = field(default_factory=lambda: np.full(2, 1 / 3))
    rim: float = float("nan")  # white share of the outer ring of the sampled disc
    stripe: float = float("nan")  # stripe evidence (> 0: the stripe model fits better)


def chromaticity(bgr: np.ndarray) -> np.ndarray:
    """(N, 3) BGR → (N, 2) (r, g) shares of r + g + b: unchanged by shading (a product)."""
    bgr = np.asarray(bgr, float).reshape(-1, 3)
    total = bgr.sum(axis=1, keepdims=True) + 3.0
    return np.column_stack([bgr[:, 2], bgr[:, 1]]) / total


def _lab_to_rg(lab) -> np.ndarray:
    px = np.clip(np.round(np.asarray(lab, float)), 0, 255).astype(np.uint8).reshape(1, 1, 3)
    return chromaticity(cv2.cvtColor(px, cv2.COLOR_LAB2BGR))[0]


def sample_balls(image_bgr: np.ndarray, fits: list[BallFit], offsets: list | None = None
                 ) -> list[np.ndarray]:
    """Per ball, (N, 3) BGR pixels inside its outline and not behind a nearer ball. With a list
    ``offsets``, each ball's (N, 2) pixel positions from its centre, in its radii, are appended
    to it."""
    h, w = image_bgr.shape[:2]
    out = []
    for i, f in enumerate(fits):
        poly = f.pixel + SAMPLE_SHRINK * (f.outline - f.pixel)
        x0, y0 = np.maximum(np.floor(poly.min(0)).astype(int), 0)
        x1, y1 = np.minimum(np.ceil(poly.max(0)).astype(int) + 1, [w, h])
        if x1 <= x0 or y1 <= y0:
            out.append(np.zeros((0, 3), np.uint8))
            if offsets is not None:
                offsets.append(np.zeros((0, 2)))
            continue
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillPoly(mask, [np.round(poly - [x0, y0]).astype(np.int32)], 1)
        for j, g in enumerate(fits):
            if j != i and g.depth < f.depth and np.linalg.norm(g.pixel - f.pixel) < (
                g.radius_px + f.radius_px
            ):
                cv2.fillPoly(mask, [np.round(g.outline - [x0, y0]).astype(np.int32)], 0)
        ys, xs = np.nonzero(mask)
        if len(xs) > MAX_SAMPLES:
            step = len(xs) / MAX_SAMPLES
            keep = (np.arange(MAX_SAMPLES) * step).astype(int)
            ys, xs = ys[keep], xs[keep]
        out.append(image_bgr[y0 + ys, x0 + xs])
        if offsets is not None:
            offsets.append((np.column_stack([x0 + xs, y0 + ys]) - f.pixel) / f.radius_px)
    return out


def white_reference(pixels: np.ndarray) -> np.ndarray:
    """(3,) BGR of the balls' white parts: the brighter quarter of the greyish ``pixels``; under
    a strongly coloured light (the brightest tenth of the pixels mostly not greyish: no white
    looks white) the brightest tenth itself, which is the white parts in that light."""
    hsv = cv2.cvtColor(pixels.reshape(-1, 1, 3), cv2.COLOR_BGR2HSV).reshape(-1, 3)
    greyish = hsv[:, 1] < WHITE_SATURATION
    total = pixels.astype(int).sum(1)
    brightest = total >= np.percentile(total, 100 - CAST_BRIGHTEST)
    if greyish[brightest].mean() < CAST_GREYISH:
        return pixels[brightest].astype(float).mean(0) + 1e-6
    bright = pixels[greyish] if greyish.sum() >= 20 else pixels
    top = bright[bright.astype(int).sum(1) >= np.percentile(bright.astype(int).sum(1), 75)]
    return top.astype(float).mean(0) + 1e-6


def describe(samples: list[np.ndarray], offsets: list | None = None,
             evidence=None) -> list[BallLook]:
    """White share and colour of each ball, white-balanced across all balls; with the pixels'
    ``offsets`` (from :func:`sample_balls`), the white share of each ball's rim too; with
    ``evidence`` (from :func:`stripe_evidences`), each ball's stripe evidence."""
    allpix = np.concatenate([s for s in samples if len(s)] or [np.zeros((1, 3), np.uint8)])
    # white balance and exposure at once: the balls' white parts become WHITE_TARGET grey
    # a veil (haze, soft focus, glare on the lens, a strong cast) lifts every pixel: where the
    # darkest ball pixels (the eight, the creases between balls) lie above where they lie in a
    # clear photo, the excess is the veil's level, taken off before the balance
    black = np.percentile(allpix.astype(float), BLACK_PERCENTILE, axis=0)
    black = np.maximum(black - VEIL_FLOOR, 0.0)
    allpix = np.clip(allpix.astype(float) - black, 0, 255)
    gain = WHITE_TARGET / white_reference(allpix.astype(np.uint8))
    white_ref = WHITE_TARGET
    looks = []
    for k, s in enumerate(samples):
        if len(s) == 0:
            looks.append(BallLook(0.0, np.array([0.0, 128, 128]), 0))
            continue
        bal = np.clip((s.astype(float) - black) * gain, 0, 255).astype(np.uint8).reshape(-1, 1, 3)
        hsv_b = cv2.cvtColor(bal, cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(float)
        lab = cv2.cvtColor(bal, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(float)
        white = (hsv_b[:, 1] < WHITE_SATURATION) & (hsv_b[:, 2] > WHITE_LEVEL * white_ref)
        share = float(white.mean())
        rim = float("nan")
        if offsets is not None:
            outer = np.linalg.norm(offsets[k], axis=1) >= RIM_FROM * SAMPLE_SHRINK
            rim = float(white[outer].mean()) if outer.sum() >= 8 else float("nan")
        vivid = ~white & (hsv_b[:, 1] >= VIVID_SATURATION)
        if vivid.sum() >= max(5, 0.25 * (~white).sum()):
            pick = vivid  # mixed white/colour edge pixels left out
        elif (~white).sum() >= 5:
            pick = ~white
        else:
            pick = np.ones(len(lab), bool)
        colour, rgb = lab[pick], bal.reshape(-1, 3)[pick].astype(float)
        # a ball's colour is read where it is purest: its most saturated coloured pixels
        # (edges mixed with white, shading and JPEG's coarse chroma all lower the chroma)
        chroma = np.hypot(colour[:, 1] - 128, colour[:, 2] - 128)
        pure = chroma >= np.percentile(chroma, PURE_PERCENTILE)
        stripe = float("nan") if evidence is None else float(evidence[k])
        looks.append(BallLook(share, np.median(colour[pure], axis=0), len(s),
                              np.median(chromaticity(rgb[pure]), axis=0), rim, stripe))
    return looks


def stripe_evidences(image_bgr: np.ndarray, fits: list[BallFit]) -> np.ndarray:
    """(n,) each fitted ball's stripe evidence (:func:`vision.image_space.stripe_evidence`:
    > 0 where a stripe's two white caps explain its white pixels better than a solid's number
    disc), read on a disc of the ball's outline radius, white-balanced on the cue ball (or the
    balls' brightest pixels)."""
    from vision.image_space import LIT_FLOOR, SAMPLE_SHRINK, _disc, ball_evidence, ball_patch

    if not fits:
        return np.zeros(0)
    centres = [f.pixel for f in fits]
    radii = [f.radius_px for f in fits]
    labs = []  # each ball's LAB pixels (for finding the cue), converted from its own patch
    for c, r in zip(centres, radii, strict=True):
        patch, origin = ball_patch(image_bgr, c, r)
        lab = cv2.cvtColor(patch, cv2.COLOR_BGR2LAB).astype(np.float32)
        labs.append(_disc(lab, np.asarray(c, float) - origin, SAMPLE_SHRINK * r))
    return ball_evidence(image_bgr, centres, radii, labs, [(MODEL_BLUR, LIT_FLOOR)])[0]


def kind_cost(number: int, white: float, rim: float = float("nan"),
              stripe: float = float("nan")) -> float:
    """How badly a ball's white pattern fits ``number``'s kind. Solids and stripes are told
    apart by the stripe evidence where it was measured (the sphere models: > 0 a stripe);
    else by the rim's white share: a solid's number disc facing the camera whitens its middle,
    never its rim; a stripe's caps always reach the rim. (The larger of the two shares called a
    solid with its disc or a glare in the middle a stripe on real photos.) Without a rim, the
    white share."""
    if number == 0:
        return above(CUE_WHITE, white, 0.04)
    if np.isfinite(stripe):
        rim_share = white if np.isnan(rim) else rim
        if number <= 8:
            return above(stripe, 0.0, STRIPE_SCALE) + above(rim_share, SOLID_WHITE, RIM_SCALE)
        return (above(0.0, stripe, STRIPE_SCALE) + above(STRIPE_WHITE[0], rim_share, RIM_SCALE)
                + above(white, STRIPE_WHITE[1], 0.03))
    stripe_evidence = white if np.isnan(rim) else rim
    if number <= 8:
        return above(stripe_evidence, SOLID_WHITE, 0.04)
    return above(STRIPE_WHITE[0], stripe_evidence, 0.04) + above(white, STRIPE_WHITE[1], 0.03)


def above(v: float, lim: float, width: float) -> float:
    return max(0.0, (v - lim) / width) ** 2


def cost_matrix(looks: list[BallLook], archetypes: dict | None = None) -> np.ndarray:
    """(balls, 16) cost of calling each ball each number."""
    arch = archetypes or ARCHETYPES
    refs_rg = {k: _lab_to_rg(v) for k, v in arch.items()}
    cost = np.zeros((len(looks), 16))
    for i, look in enumerate(looks):
        for n in range(16):
            base = n if n <= 8 else n - 8
            c = kind_cost(n, look.white, look.rim, look.stripe)
            if n == 8:  # glossy black: highlights whiten it and it mirrors the cloth's tint,
                # so its chromaticity is noise; it is told by being dark and nearly grey
                c = above(look.white, EIGHT_WHITE, 0.06)
                c += max(0.0, (look.lab[0] - arch[8][0]) / EIGHT_LIGHTNESS) ** 2
                c += float((look.lab[1] - 128) ** 2 + (look.lab[2] - 128) ** 2) / EIGHT_CHROMA**2
            elif n != 0:
                # the colour by its (r, g) chromaticity (unchanged by shading) and by its LAB
                # hue and chroma: the chromaticity of one hue and chroma changes with the
                # lightness (real reds, lighter than the renderer's, read as its darker maroon)
                ref = np.asarray(arch[base], float)
                d_rg = look.rg - refs_rg[base]
                c += float(d_rg @ d_rg) / CHROMA_SCALE**2
                d_ab = look.lab[1:] - ref[1:]
                c += float(d_ab @ d_ab) / AB_SCALE**2
                c += float((look.lab[0] - ref[0]) / LIGHTNESS_SCALE) ** 2
            else:  # the cue's few non-white pixels are grey shading, not a colour
                chroma2 = float((look.lab[1] - 128) ** 2 + (look.lab[2] - 128) ** 2)
                c += chroma2 / COLOUR_SCALE**2 * min(1.0, 4 * (1 - look.white))
            cost[i, n] = c
    return cost


BY_COLOUR = (0, 8)  # the numbers told by their colour alone (white; black), decided first


def identify(looks: list[BallLook], archetypes: dict | None = None):
    """One-to-one numbering: (numbers (n,), confidence (n,), cost (n,)).

    The cue and the eight are told by their colour alone (the whitest ball; the dark, nearly
    grey one), which the view changes little; a solid or a stripe partly by its white pattern,
    which the view can hide (a stripe seen with its band facing the camera shows no white, a
    solid's number disc facing it a white patch). So a ball that is the likeliest of all for
    ``BY_COLOUR``'s number and whose own likeliest number it is, takes it first; the rest are
    numbered by an optimal assignment (Hungarian, not greedy), which can no longer trade the
    eight away to fit doubtful kinds (before: a photo whose stripes all looked solid gave the
    8 to a dark blue ball and a stripe's number to the eight)."""
    cost = cost_matrix(looks, archetypes)
    if len(looks) == 0:
        return np.zeros(0, int), np.zeros(0), np.zeros(0)
    numbers = np.full(len(looks), -1)
    for n in BY_COLOUR:
        i = int(np.argmin(cost[:, n]))
        if numbers[i] < 0 and int(np.argmin(cost[i])) == n:
            numbers[i] = n
    rest = np.flatnonzero(numbers < 0)
    free = np.setdiff1d(np.arange(16), numbers[numbers >= 0])
    rows, cols = linear_sum_assignment(cost[np.ix_(rest, free)])
    numbers[rest[rows]] = free[cols]
    assigned = cost[np.arange(len(looks)), numbers]
    conf = np.zeros(len(looks))
    for i in range(len(looks)):
        others = np.delete(cost[i], numbers[i])
        margin = max(0.0, float(others.min() - assigned[i])) if len(others) else 10.0
        conf[i] = (1 - np.exp(-margin / 2)) * np.exp(-assigned[i] / 20)
    return numbers, conf, assigned


def english_set(looks: list[BallLook]) -> tuple[int, int] | None:
    """(plain reds, plain yellows) where the balls look like an English pool set, else None.

    An American set has one red and one yellow solid, each with a white number disc; an English
    set seven of each, plain. The cue (whitest) and the black (darkest) are left out first."""
    if len(looks) < ENGLISH_MIN_PLAIN:
        return None
    rest = [k for k in looks if k.white < CUE_WHITE and k.lab[0] > 60]
    reds = yellows = 0
    for k in rest:
        if k.white > PLAIN_WHITE:
            continue
        a, b = k.lab[1] - 128, k.lab[2] - 128
        if np.hypot(a, b) < 25:
            continue
        hue = np.degrees(np.arctan2(b, a)) % 360
        if hue < 60 or hue > 340:
            reds += 1
        elif 60 <= hue < 105:
            yellows += 1
    if reds + yellows >= ENGLISH_MIN_PLAIN and reds + yellows >= ENGLISH_SHARE * len(rest):
        return reds, yellows
    return None


def calibrate_archetypes(image_bgr: np.ndarray, known: np.ndarray, params, calibration=None):
    """Archetype colours measured from one photo of a known layout ``known`` (16, 2) m.

    Each detected ball is matched to the nearest known ball (within a radius); solids and
    stripes of the same colour are averaged. Returns a table like :data:`ARCHETYPES`.
    """
    from physics.errors import BadInput
    from vision.balls import find_balls
    from vision.table import find_table

    view = find_table(image_bgr, params, calibration)
    fits = find_balls(image_bgr, view, params)
    offsets: list = []
    looks = describe(sample_balls(image_bgr, fits, offsets), offsets)
    found: dict[int, list[np.ndarray]] = {}
    for f, look in zip(fits, looks, strict=True):
        d = np.linalg.norm(np.asarray(known, float) - f.xy, axis=1)
        n = int(np.nanargmin(d)) if np.isfinite(d).any() else -1
        if n > 0 and d[n] < params.ball.radius:
            found.setdefault(n if n <= 8 else n - 8, []).append(look.lab)
    table = {k: list(map(float, v)) for k, v in ARCHETYPES.items()}
    for base, labs in found.items():
        table[base] = [float(v) for v in np.mean(labs, axis=0)]
    if not found:
        raise BadInput("no ball of the known layout was found in the calibration photo",
                       hint="photograph the known layout with the whole table in view",
                       code="no_balls")
    return table
