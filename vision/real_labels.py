"""The labelled real photos: what a person saw in each photo of ``shared/data/real-photos``.

The labels live in ``vision/data/real_labels.json`` (the photos do not: they are other people's,
several without a licence, and stay outside the package). One JSON object::

    {"format": "poolbot-real-labels/1",
     "photos": {"<file name>": {
        "width": 2560, "height": 1440,        # px, after the EXIF orientation (as OpenCV reads)
        "cloth": "green", "view": "overhead", # as INDEX.csv says
        "set": "american" | "english",        # English pool: plain reds and yellows, no numbers
        "split": "tune" | "held-out",         # the bench's split (below)
        "corners": [[u, v] × 4] | null,       # px, the cloth outline (below)
        "corners_from": "hand" | "finder, checked by eye" | null,
        "table": {"length": m, "width": m, "ball_radius": m} | null,   # estimated (below)
        "balls": [{"px": [u, v], "r": px, "id": 0-15 | null,
                   "kind": "cue" | "eight" | "solid" | "stripe" | "red" | "yellow" | "unknown",
                   "partial": true}]          # "partial" only where the frame cuts the ball
     }}}

- ``corners``: the four corners of the cloth outline — where the cloth-covered cushions meet the
  rail, the edge the table finder fits (:mod:`vision.table`) — each the intersection of two
  fitted rail lines (inside a pocket's hole, where the corner itself cannot be seen), in table
  order: 0 the corner at ``(-cw, -cw)`` of the table frame (DESIGN.md), then counter-clockwise
  seen from above, as :func:`vision.table.find_table` orders them (a negative shoelace area in
  picture coordinates, ``y`` down). A table is symmetric: the corner given as 0 may be
  either end; scorers accept the two orders 180° apart. The cushion-nose corners (the playing
  surface) are these moved ``params.camera.cushion_width`` inwards in the table frame. ``null``
  where the photo does not show enough of the four rails to place them (a table cut by the frame,
  a strong wide-angle distortion), or where they were not placed.
- ``corners_from``: ``"hand"`` where they were read off zoomed crops with a pixel grid (points on
  each rail line, intersected); ``"finder, checked by eye"`` where the table finder of the
  project at the time proposed them and they were kept only because they lay on the seam at 2:1
  zoom (a few pixels).
- ``balls``: every ball on the cloth (not those in pocket nets or ball returns): ``px`` the centre
  of its outline in the picture, ``r`` its outline radius; placed by hand or by a circle fit of
  a hand-placed start checked by eye (a few pixels; more for balls blurred, touching, in a rack).
  ``id`` only where the number can be read or the colour and kind leave one number (the yellow
  solid is 1); else the ``kind`` where it can be told; ``"unknown"`` where not even that.
- ``split``: ``"held-out"`` for the photos of the tables set aside on 2026-12-15 (five tables,
  six photos: ``dapeef_red``, ``gg_green``, ``james_burgundy`` ×2, ``leojacob``, ``zhekai``): the
  detector's changes from then on are made looking at the ``"tune"`` photos only, and the bench
  prints the held-out photos' figures apart. Earlier changes had seen all 21 photos, so even the
  held-out figures are only partly unseen; a table is never split between the two.
- ``table``: the playing area and ball radius the photo's table seems to have, estimated from the
  balls' apparent size against the outline (assuming a 57.2 mm ball, 50.8 mm in English sets,
  a 2:1 table and 50 mm cushions). These are not measured: they are what a user of that table
  would configure (``table.length``/``width``, ``ball.radius``). Photos of one table share its
  estimate; the ``kento_*`` table (no outline labelled) is estimated from the spacing of its far
  rail's corner and side pockets (half the length) against the balls beside them.

:func:`load` reads and checks the file; :func:`outline_homography` maps a photo's pixels to its
table frame through its labelled corners.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physics.errors import BadInput

FORMAT = "poolbot-real-labels/1"
KINDS = ("cue", "eight", "solid", "stripe", "red", "yellow", "unknown")
SETS = ("american", "english")
SPLITS = ("tune", "held-out")
DEFAULT_PATH = Path(__file__).resolve().parent / "data" / "real_labels.json"


@dataclass(frozen=True)
class BallLabel:
    px: np.ndarray  # (2,) px
    r: float  # px
    id: int | None
    kind: str
    partial: bool = False


@dataclass(frozen=True)
class PhotoLabel:
    file: str
    width: int
    height: int
    cloth: str
    view: str
    set: str
    corners: np.ndarray | None  # (4, 2) px, table order
    corners_from: str | None
    table: dict | None
    balls: tuple[BallLabel, ...]
    split: str = "tune"

    @property
    def english(self) -> bool:
        return self.set == "english"

    def params(self, params):
        """``params`` with this photo's table size (where estimated)."""
        if not self.table:
            return params
        return params.with_values({
            "table": {"length": self.table["length"], "width": self.table["width"]},
            "ball": {"radius": self.table["ball_radius"]},
        })


def kind_of(number: int) -> str:
    return "cue" if number == 0 else "eight" if number == 8 else "solid" if number < 8 else "stripe"


def load(path: str | Path | None = None) -> dict[str, PhotoLabel]:
    """The labels by file name; a malformed file raises BadInput naming the photo and field."""
    path = Path(path) if path else DEFAULT_PATH
    try:
        raw = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise BadInput(f"label file {path} unreadable: {exc}",
                       hint="give the labels written by the project (vision/data)") from None
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        raise BadInput(f"label file {path} is not in the format {FORMAT}",
                       hint="see vision/real_labels.py for the format")
    out = {}
    for name, p in raw.get("photos", {}).items():
        out[name] = _photo(name, p)
    return out


def _photo(name: str, p: dict) -> PhotoLabel:
    def bad(what: str):
        return BadInput(f"label of {name}: {what}", hint="see vision/real_labels.py for the format")

    try:
        width, height = int(p["width"]), int(p["height"])
        corners = p.get("corners")
        if corners is not None:
            corners = np.asarray(corners, float)
            if corners.shape != (4, 2) or not np.isfinite(corners).all():
                raise bad("corners must be four [u, v] pixels")
            if _signed_area(corners) >= 0:
                raise bad("corners must run in table order (counter-clockwise seen from above)")
        balls = []
        for b in p["balls"]:
            px = np.asarray(b["px"], float)
            if px.shape != (2,) or not np.isfinite(px).all():
                raise bad(f"ball centre {b['px']} is not a pixel")
            bid = b.get("id")
            kind = b["kind"]
            if kind not in KINDS:
                raise bad(f"ball kind {kind!r} is not one of {', '.join(KINDS)}")
            if bid is not None and (not 0 <= int(bid) <= 15 or kind_of(int(bid)) != kind):
                raise bad(f"ball id {bid} does not fit its kind {kind!r}")
            partial = bool(b.get("partial", False))
            inside = -0.5 <= px[0] <= width - 0.5 and -0.5 <= px[1] <= height - 0.5
            if not inside and not partial:
                raise bad(f"ball at {b['px']} lies outside the {width}×{height} photo")
            balls.append(BallLabel(px, float(b["r"]), None if bid is None else int(bid), kind,
                                   partial))
        if p.get("set") not in SETS:
            raise bad(f"set must be one of {', '.join(SETS)}")
        if p.get("split", "tune") not in SPLITS:
            raise bad(f"split must be one of {', '.join(SPLITS)}")
        return PhotoLabel(name, width, height, p.get("cloth", ""), p.get("view", ""), p["set"],
                          corners, p.get("corners_from"), p.get("table"), tuple(balls),
                          p.get("split", "tune"))
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, BadInput):
            raise
        raise bad(f"missing or malformed field ({exc})") from None


def _signed_area(c: np.ndarray) -> float:
    """Shoelace area in picture coordinates (y down): negative in table order."""
    return 0.5 * float(np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1]))


def outline_homography(label: PhotoLabel, params):
    """The camera that sees ``label``'s outline corners where they are (a
    :class:`vision.camera.Pinhole`), for the photo's own table (``label.params``)."""
    import cv2

    from vision.camera import pose_from_homography, prior_focal
    from vision.table import outline_points

    H = cv2.getPerspectiveTransform(outline_points(params).astype(np.float32),
                                    label.corners.astype(np.float32))
    f0 = prior_focal(params.camera.focal_ratio, label.width, label.height)
    return pose_from_homography(H, label.width, label.height, f0,
                                plane_z=params.camera.cushion_height)


def pixels_to_table(cam, pixels: np.ndarray, z: float) -> np.ndarray:
    """(N, 2) pixels → (N, 2) table-frame points of the plane at height ``z`` (m)."""
    H = np.linalg.inv(cam.plane_homography(z))
    p = np.column_stack([np.asarray(pixels, float).reshape(-1, 2), np.ones(len(pixels))]) @ H.T
    return p[:, :2] / p[:, 2:3]
