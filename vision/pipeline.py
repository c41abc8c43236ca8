"""The vision stage as one call: photo → table state (seed §3.2.4, batch sequential).

:func:`detect` runs find table → find balls → identify → validate and returns a
:class:`Detection`; every failure a user can fix is a :class:`BadInput` with the seed's
troubleshooting hints (§8.2.1). A doubtful ball is never a failure: it is numbered as well as it
can be, with its confidence and a warning (the ``detect --json`` contract of DESIGN.md).
:func:`decode_image` turns uploaded bytes into an image safely; :func:`draw` annotates a photo
with what was found; :func:`overlay` gives the dashboard's correction view what it draws over
the photo (each ball's pixel, radius and confidence, and the pixel → table mapping for a drag).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from physics import table_state
from physics.errors import BadInput
from physics.params import Params
from vision.balls import MAX_BALLS, BallFit, find_balls, most_ball_like
from vision.identify import (
    UNIDENTIFIABLE_COST,
    describe,
    english_set,
    identify,
    sample_balls,
    stripe_evidences,
)
from vision.lens import Lens
from vision.table import HINT_VISION, TableView, find_table

LOW_CONFIDENCE = 0.3  # a ball identified with less confidence gets a warning


@dataclass
class Detection:
    """``balls`` (16, 2) m, NaN for absent; ``confidence`` (16,) 0-1 (0 for absent);
    ``warnings``; ``corners`` (4, 2) px of the table outline in table order; ``fits`` the
    detected balls (pixel outlines, for drawing) with ``numbers`` (n,) their ball ids."""

    balls: np.ndarray
    confidence: np.ndarray
    warnings: list[str]
    corners: np.ndarray
    fits: list[BallFit] = field(default_factory=list)
    numbers: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    view: TableView | None = None
    lens: Lens | None = None  # the distortion removed before reading (vision.lens), if any

    def pixels(self) -> np.ndarray:
        """(n, 2) px: the projected centre of each detected ball (order of ``fits``)."""
        return np.array([f.pixel for f in self.fits], float).reshape(-1, 2)

    def to_json(self) -> dict:
        return {
            "balls": table_state.to_json(self.balls),
            "confidence": [round(float(c), 4) for c in self.confidence],
            "warnings": list(self.warnings),
        }


class IdentificationRefused(BadInput):
    """The table and balls were found but the balls cannot be numbered (an English pool set);
    ``located`` holds what was found."""

    def __init__(self, detail: str, hint: str, code: str, located: Detection):
        super().__init__(detail, hint, code)
        self.located = located


def detect(image_bgr: np.ndarray, params: Params, calibration=None, archetypes=None) -> Detection:
    """Photo (BGR uint8) → :class:`Detection`.

    Raises BadInput only where the photo gives no table state at all: no table (``no_table``),
    no ball on it (``no_balls``), or balls that cannot be numbered because the set has no
    numbers (an English pool set: :class:`IdentificationRefused`, ``english_pool_set``). A doubtful
    ball never refuses the photo: it gets its best number, a low confidence and a warning.
    """
    image_bgr = _check_image(image_bgr)
    view = find_table(image_bgr, params, calibration)
    lens = view.lens
    if lens is not None:  # the rails bow: a wide-angle lens; read the photo undistorted
        straight = lens.undistort(image_bgr)
        try:
            view = find_table(straight, params, None)
        except BadInput:
            lens = None
        else:
            image_bgr = straight
    warnings = list(view.warnings)
    if lens is not None:
        warnings = [w for w in view.warnings if "rail looks curved" not in w]
        warnings.append(f"the lens bends the rails (radial distortion k = {lens.k:.3f}, "
                        "division model): the photo was read undistorted")
    fits = find_balls(image_bgr, view, params)
    if not fits:
        raise BadInput("no balls found on the table", hint=HINT_VISION, code="no_balls")
    if len(fits) > MAX_BALLS:
        fits = most_ball_like(image_bgr, fits, view, params)
        dropped = fits[MAX_BALLS:]
        fits = fits[:MAX_BALLS]
        warnings.append(f"{MAX_BALLS + len(dropped)} ball-like shapes found on the table, at most "
                        f"{MAX_BALLS} balls can be there: the {len(dropped)} least ball-like "
                        "(little cloth around them, or part of something larger: a hand, an "
                        "arm) left out")
    offsets: list = []
    looks = describe(sample_balls(image_bgr, fits, offsets), offsets,
                     stripe_evidences(image_bgr, fits))
    numbers, conf, cost = identify(looks, archetypes)
    corners = view.corners
    if lens is not None:  # what is reported in pixels is in the photo as it came
        corners = lens.distort(corners)
        fits = [replace(f, pixel=lens.distort(f.pixel), outline=lens.distort(f.outline))
                for f in fits]
    located = Detection(np.full((16, 2), np.nan), np.zeros(16), warnings, corners, fits,
                        np.full(len(fits), -1), view, lens)
    english = english_set(looks)
    if english is not None:
        reds, yellows = english
        raise IdentificationRefused(
            f"this looks like an English pool set ({reds} plain red and {yellows} plain yellow "
            f"balls among {len(fits)} on the table): identifying its balls is not supported",
            hint="poolbot plays American 8-ball with numbered balls (1-7 solids, 9-15 stripes); "
            "the table and the balls were found",
            code="english_pool_set", located=located,
        )
    balls = np.full((16, 2), np.nan)
    confidence = np.zeros(16)
    for f, n, c, k in zip(fits, numbers, conf, cost, strict=True):
        balls[n] = f.xy
        confidence[n] = c
        if k > UNIDENTIFIABLE_COST:
            warnings.append(f"ball {n} at ({f.xy[0]:.3f}, {f.xy[1]:.3f}) m matches no ball's "
                            f"colours well: numbered {n} as the best guess ({c:.2f})")
        elif c < LOW_CONFIDENCE:
            warnings.append(f"ball {n} identified with low confidence ({c:.2f})")
    try:
        table_state.validate(balls, params)
    except BadInput as exc:
        warnings.append(f"the table state is not sound: {exc.detail}")
    return Detection(balls, confidence, warnings, corners, fits, numbers, view, lens)


def _check_image(image) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise BadInput("the image must be an 8-bit picture", hint="send a JPEG or PNG photo",
                       code="bad_image")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise BadInput("the image must be a colour picture", hint="send a colour photo",
                       code="bad_image")
    if image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if min(image.shape[:2]) < 120:
        raise BadInput(f"the image is too small ({image.shape[1]}×{image.shape[0]})",
                       hint="send a photo of at least 640×480 showing the whole table",
                       code="bad_image")
    return image


def decode_image(data: bytes, max_pixels: int | None = None) -> np.ndarray:
    """JPEG/PNG bytes → BGR image, upright: a phone's EXIF orientation is applied (OpenCV's
    ``IMREAD_COLOR`` does so; never pass ``IMREAD_IGNORE_ORIENTATION``). The header's size is
    checked before decoding."""
    limit = max_pixels or Params().camera.max_image_pixels
    if not isinstance(data, bytes | bytearray | memoryview) or len(data) == 0:
        raise BadInput("no image data received", hint="send a JPEG or PNG photo",
                       code="bad_image")
    data = bytes(data)
    size = _header_size(data)
    if size is None:
        raise BadInput("the data is not a JPEG or PNG image",
                       hint="send the photo as JPEG or PNG (not HEIC, not a text file)",
                       code="bad_image")
    if size[0] * size[1] > limit:
        raise BadInput(f"the image is too large ({size[0]}×{size[1]} px)",
                       hint=f"send at most {limit // 1_000_000} megapixels", code="bad_image")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise BadInput("the image is damaged and cannot be decoded",
                       hint="take the photo again", code="bad_image")
    return image


def _header_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG IHDR or a JPEG SOF marker, or None if neither."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24:
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if data[:2] != b"\xff\xd8":
        return None
    i = 2
    while i + 9 < len(data):
        if data[i] != 0xFF:
            i += 1
            continue
        marker = data[i + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7 or marker == 0xFF:
            i += 1 if marker == 0xFF else 2
            continue
        length = int.from_bytes(data[i + 2 : i + 4], "big")
        if marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE,
                      0xCF):
            h = int.from_bytes(data[i + 5 : i + 7], "big")
            w = int.from_bytes(data[i + 7 : i + 9], "big")
            return w, h
        i += 2 + length
    return None


def overlay(detection: Detection, params: Params) -> dict:
    """What the dashboard's correction view draws over the photo, in the photo's own pixels:
    ``image`` [width, height]; ``pixels`` and ``radii`` per ball id (16, null for absent);
    ``to_table`` the 3×3 homography from a pixel to the table point ``(x, y)`` of the plane of the
    ball centres (``z = R``), so that a ball dragged on the photo lands where it was dropped;
    ``lens`` ``[k, cx, cy, scale]`` where a distortion was removed: a photo pixel is first
    undistorted (``vision.lens``'s division model), then mapped by ``to_table``."""
    pixels: list = [None] * 16
    radii: list = [None] * 16
    for f, n in zip(detection.fits, detection.numbers, strict=False):
        if 0 <= int(n) < 16:
            pixels[int(n)] = [round(float(f.pixel[0]), 1), round(float(f.pixel[1]), 1)]
            radii[int(n)] = round(float(f.radius_px), 1)
    out: dict = {"pixels": pixels, "radii": radii, "image": None, "to_table": None, "lens": None}
    if detection.lens is not None:
        lens = detection.lens
        out["lens"] = [lens.k, *map(float, lens.centre), lens.scale]
    view = detection.view
    if view is not None:
        cam = view.camera
        out["image"] = [int(cam.width), int(cam.height)]
        H = np.linalg.inv(cam.plane_homography(params.ball.radius))
        out["to_table"] = (H / H[2, 2]).tolist()
    return out


def draw(image_bgr: np.ndarray, detection: Detection) -> np.ndarray:
    """The photo annotated: table outline, each ball's outline, number and confidence."""
    out = image_bgr.copy()
    scale = max(1.0, max(out.shape[:2]) / 1500)
    thick = max(1, round(2 * scale))
    cv2.polylines(out, [np.round(detection.corners).astype(np.int32)], True, (0, 255, 255),
                  thick, cv2.LINE_AA)
    for f, n in zip(detection.fits, detection.numbers, strict=False):
        cv2.polylines(out, [np.round(f.outline).astype(np.int32)], True, (0, 0, 255), thick,
                      cv2.LINE_AA)
        label = f"{n} {detection.confidence[n]:.2f}"
        org = (int(f.pixel[0] + f.radius_px), int(f.pixel[1] - f.radius_px))
        cv2.putText(out, label, org, cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, (0, 0, 0),
                    thick + 2, cv2.LINE_AA)
        cv2.putText(out, label, org, cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, (255, 255, 255),
                    thick, cv2.LINE_AA)
    return out
