"""The synthetic camera: a table state drawn as a phone would photograph it.

Perspective from a camera pose (:mod:`vision.camera`), the cloth (any colour), cloth-covered
cushions, wooden rails with diamonds and an apron, pockets, shaded balls (solids with number
discs, stripes with a white band either side) in random orientations with specular highlights and
soft shadows, optionally a cue stick across the table, uneven light (lamps over the table, a
colour tint, vignetting), sensor noise, lens blur and JPEG compression. Everything random comes
from ``seed``: the same call gives the same picture. It is the virtual robot's camera and the
source of labelled test images (render → detect → compare).

Balls are ray-cast exactly (with anti-aliased edges), so a detected centre can be compared to the
truth to a fraction of a millimetre; flat parts (cloth, rails, pockets) are projected polygons.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from physics.geometry import table_geometry
from physics.params import Params
from vision.camera import Pinhole, phone_pose, prior_focal

# Paint of the balls (sRGB). Stripes 9-15 use the colour of number - 8 with a white band.
BALL_PAINT = {
    0: (240, 238, 228),
    1: (245, 190, 20),
    2: (25, 55, 165),
    3: (205, 30, 30),
    4: (95, 40, 135),
    5: (245, 105, 25),
    6: (20, 120, 60),
    7: (125, 30, 35),
    8: (22, 22, 24),
}
BALL_WHITE = (240, 238, 228)
STRIPE_HALF = 0.5  # the band covers |z_ball| < this on the unit sphere
NUMBER_DISC = math.radians(27)  # angular radius of the white number disc
CLOTHS = {  # named cloth colours, sRGB
    "green": (40, 110, 60),
    "blue": (30, 95, 160),
    "teal": (20, 120, 125),
    "red": (140, 25, 50),
}
WOOD = (95, 55, 30)
APRON_DEPTH = 0.22  # m of apron below the rail top
SIDE_POCKET_OFFSET = 0.035  # m, side pocket centre outside the nose line
CORNER_POCKET_OFFSET = 0.022  # m, corner pocket centre outside the corner, along each axis
POCKET_RADIUS = 0.062  # m


def cloth_rgb(cloth) -> tuple[int, int, int]:
    """A cloth given by name (``green``, ``blue``, ``teal``, ``red``) or ``(r, g, b)``."""
    if isinstance(cloth, str):
        if cloth in CLOTHS:
            return CLOTHS[cloth]
        try:
            parts = tuple(int(p) for p in cloth.split(","))
        except ValueError:
            parts = ()
        if len(parts) != 3:
            from physics.errors import BadInput

            raise BadInput(
                f"unknown cloth colour {cloth!r}",
                hint=f"use one of {', '.join(CLOTHS)} or 'r,g,b'",
            )
        cloth = parts
    return tuple(int(min(255, max(0, v))) for v in cloth)


def render(
    balls: np.ndarray,
    params: Params,
    elevation_deg: float | None = None,
    azimuth_deg: float | None = None,
    cloth=None,
    seed: int = 0,
    width: int | None = None,
    height: int | None = None,
    **options,
) -> np.ndarray:
    """A BGR uint8 photo of ``balls`` (16, 2) (NaN rows absent). See :func:`render_scene`."""
    return render_scene(
        balls, params, elevation_deg, azimuth_deg, cloth, seed, width, height, **options
    )[0]


def render_scene(
    balls: np.ndarray,
    params: Params,
    elevation_deg: float | None = None,
    azimuth_deg: float | None = None,
    cloth=None,
    seed: int = 0,
    width: int | None = None,
    height: int | None = None,
    *,
    light: float = 1.0,
    tint: float = 0.06,
    noise: float = 2.5,
    blur: float = 0.8,
    jpeg_quality: int | None = 90,
    cue_stick: bool = False,
    roll_deg: float = 0.0,
    jitter: bool = True,
    end_rails_rgb=None,
) -> tuple[np.ndarray, Pinhole]:
    """The photo and the camera that took it.

    ``light`` scales the brightness, ``tint`` the random colour cast, ``noise`` the sensor noise
    (8-bit levels, 1 sigma), ``blur`` the lens blur (px at 4032 wide); ``jpeg_quality=None`` skips
    the compression. ``jitter`` moves the aim point and roll a little, as a hand would.
    """
    cam_p = params.camera
    rng = np.random.default_rng(seed)
    width = int(width or cam_p.image_width)
    height = int(height or cam_p.image_height)
    elevation = cam_p.elevation_deg if elevation_deg is None else float(elevation_deg)
    azimuth = cam_p.azimuth_deg if azimuth_deg is None else float(azimuth_deg)
    cloth_col = np.array(cloth_rgb(cam_p.cloth_color if cloth is None else cloth), float)
    L, W, h = params.table.length, params.table.width, cam_p.cushion_height
    cw, rw = cam_p.cushion_width, cam_p.rail_width
    outer = _rect(-cw - rw, -cw - rw, L + cw + rw, W + cw + rw)
    target = np.array([L / 2, W / 2, 0.0])
    if jitter:
        target[:2] += rng.normal(0, 0.015, 2)
        roll_deg = roll_deg + rng.normal(0, 1.0)
    outline = np.concatenate([_at(outer, h), _at(outer, h - APRON_DEPTH)])
    cam = phone_pose(
        outline, target, elevation, azimuth, prior_focal(cam_p.focal_ratio, width, height), width,
        height,
        fill=0.92, roll_deg=roll_deg,
    )

    img = np.empty((height, width, 3), np.uint8)
    floor = rng.uniform(25, 70) * np.array([1.0, 0.9, 0.85])
    img[:] = floor[::-1].astype(np.uint8)  # BGR
    _fill(img, cam, [_at(outer, h), _at(outer, h - APRON_DEPTH)], np.array(WOOD) * 0.45, hull=True)
    _fill(img, cam, [_at(outer, h)], WOOD)
    if end_rails_rgb is not None:
        for x0 in (-cw - rw, L + cw):
            _fill(img, cam, [_at(_rect(x0, -cw, x0 + rw, W + cw), h)], end_rails_rgb)
    _diamonds(img, cam, params)
    _fill(img, cam, [_at(_rect(-cw, -cw, L + cw, W + cw), h)], cloth_col * 0.93)
    cloth_mask = np.zeros((height, width), np.uint8)
    nose = cam.project(_at(_rect(0, 0, L, W), h))
    cv2.fillPoly(cloth_mask, [np.round(nose * 16).astype(np.int32)], 1, cv2.LINE_8, 4)
    fill_convex(img, nose, cloth_col)
    for centre in _pocket_centres(params):
        circle = np.array(
            [[centre[0] + POCKET_RADIUS * math.cos(a), centre[1] + POCKET_RADIUS * math.sin(a), h]
             for a in np.linspace(0, 2 * math.pi, 48, endpoint=False)]
        )
        _fill(img, cam, [circle], (8, 8, 8))

    lamp = np.array([rng.normal(0, 0.25), rng.normal(0, 0.25), 1.0])
    lamp /= np.linalg.norm(lamp)
    balls = np.asarray(balls, float)
    present = [n for n in range(16) if not np.isnan(balls[n, 0])]
    R = params.ball.radius
    centres = {n: np.array([balls[n, 0], balls[n, 1], R]) for n in present}
    _shadows(img, cloth_mask, cam, centres, R, lamp)
    order = sorted(present, key=lambda n: -cam.depth(centres[n]))
    for n in order:
        rot = _random_rotation(rng)
        _ball(img, cam, n, centres[n], R, rot, lamp, params)
    if cue_stick and present:
        _cue_stick(img, cam, centres[present[0]], R, rng)

    gain = _illumination(cam, params, rng, light)
    cast = 1 + rng.uniform(-tint, tint, 3)
    out = img.astype(np.float32)
    out *= gain[..., None]
    out *= cast[::-1].astype(np.float32)
    scale = width / 4032
    if blur > 0:
        s = blur * max(scale, 0.35)
        out = cv2.GaussianBlur(out, (0, 0), s)
    if noise > 0:
        n_img = np.empty((height, width, 3), np.float32)
        cv2.setRNGSeed(int(rng.integers(2**31)))  # OpenCV's own generator, seeded from ours
        cv2.randn(n_img, 0, float(noise))
        out += n_img
    photo = np.clip(out, 0, 255).astype(np.uint8)
    if jpeg_quality:
        ok, buf = cv2.imencode(".jpg", photo, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        photo = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return photo, cam


def _rect(x0, y0, x1, y1) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def _at(xy: np.ndarray, z: float) -> np.ndarray:
    return np.column_stack([xy, np.full(len(xy), z)])


def _fill(img, cam: Pinhole, polygons, rgb, hull: bool = False) -> None:
    pts = [cam.project(p) for p in polygons]
    if hull:
        pts = [cv2.convexHull(np.concatenate(pts).astype(np.float32)).reshape(-1, 2)]
    for poly in pts:
        fill_convex(img, poly, rgb)


def fill_convex(img, poly: np.ndarray, rgb) -> None:
    """Fill the convex polygon ``poly`` (N, 2) px with exact anti-aliased edges (the coverage of
    each edge pixel from its signed distance), so that edges sit where the geometry says."""
    poly = np.asarray(poly, float)
    area = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    if area < 0:
        poly = poly[::-1]
    bgr = np.asarray(rgb, np.float32)[::-1]
    h, w = img.shape[:2]
    inner = np.zeros((h, w), np.uint8)
    cv2.fillPoly(inner, [np.round(poly * 16).astype(np.int32)], 1, cv2.LINE_8, 4)
    band = np.zeros((h, w), np.uint8)
    cv2.polylines(band, [np.round(poly * 16).astype(np.int32)], True, 1, 5, cv2.LINE_8, 4)
    img[(inner > 0) & (band == 0)] = bgr.astype(np.uint8)
    ys, xs = np.nonzero(band)
    if len(xs) == 0:
        return
    q = np.stack([xs, ys], axis=1).astype(float)
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.linalg.norm(d, axis=1, keepdims=True)
    # signed distance inside each edge (the polygon is counter-clockwise in x-right, y-down
    # coordinates after the flip above, so the inner side is +n)
    sd = ((q[:, None, :] - a[None]) * n[None]).sum(-1).min(axis=1)
    cover = np.clip(sd + 0.5, 0, 1).astype(np.float32)[:, None]
    img[ys, xs] = (img[ys, xs].astype(np.float32) * (1 - cover) + bgr * cover).astype(np.uint8)


def _diamonds(img, cam: Pinhole, params: Params) -> None:
    L, W = params.table.length, params.table.width
    c = params.camera
    mid = c.cushion_width + c.rail_width / 2
    spots = [(L * k / 8, -mid) for k in range(1, 8) if k != 4]
    spots += [(L * k / 8, W + mid) for k in range(1, 8) if k != 4]
    spots += [(-mid, W * k / 4) for k in range(1, 4)] + [(L + mid, W * k / 4) for k in range(1, 4)]
    for x, y in spots:
        ring = np.array(
            [[x + 0.008 * math.cos(a), y + 0.008 * math.sin(a), c.cushion_height]
             for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
        )
        _fill(img, cam, [ring], (225, 220, 200))


def _pocket_centres(params: Params) -> list[tuple[float, float]]:
    return table_geometry(params).pocket_points(CORNER_POCKET_OFFSET, SIDE_POCKET_OFFSET)


def _random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    a, b, c, d = q
    return np.array(
        [
            [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
            [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d],
        ]
    )


def _bbox(img, cam: Pinhole, points: np.ndarray, pad: int = 2):
    px = cam.project(points)
    x0, y0 = np.floor(px.min(axis=0)).astype(int) - pad
    x1, y1 = np.ceil(px.max(axis=0)).astype(int) + pad
    hgt, wid = img.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, wid), min(y1, hgt)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1


def _pixel_rays(cam: Pinhole, box):
    x0, y0, x1, y1 = box
    u, v = np.meshgrid(np.arange(x0, x1, dtype=float), np.arange(y0, y1, dtype=float))
    return cam.rays(np.stack([u, v], axis=-1))


def _cube(centre, r) -> np.ndarray:
    d = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    return centre + r * d


def _shadows(img, cloth_mask, cam: Pinhole, centres: dict, R: float, lamp: np.ndarray) -> None:
    """Soft shadows and contact darkening on the cloth around each ball."""
    C = cam.centre
    for S in centres.values():
        foot = S - lamp * (S[2] / lamp[2])
        pts = np.concatenate([_cube(foot, 1.8 * R), _cube(S, 1.8 * R)])
        pts[:, 2] = 0.0
        box = _bbox(img, cam, pts)
        if box is None:
            continue
        x0, y0, x1, y1 = box
        d = _pixel_rays(cam, box)
        t = -C[2] / np.where(d[..., 2] < -1e-9, d[..., 2], -1e-9)
        P = C + d * t[..., None]
        rel = S - P
        along = rel @ lamp
        perp = np.linalg.norm(rel - along[..., None] * lamp, axis=-1)
        shade = 0.45 * np.clip((1.25 * R - perp) / (0.6 * R), 0, 1)
        contact = np.linalg.norm(P[..., :2] - S[:2], axis=-1)
        shade = np.maximum(shade, 0.55 * np.exp(-((contact / (0.75 * R)) ** 2)))
        shade *= cloth_mask[y0:y1, x0:x1] > 0
        patch = img[y0:y1, x0:x1].astype(np.float32)
        img[y0:y1, x0:x1] = (patch * (1 - shade[..., None])).astype(np.uint8)


def _ball(img, cam: Pinhole, n: int, S, R, rot, lamp, params: Params) -> None:
    box = _bbox(img, cam, _cube(S, R))
    if box is None:
        return
    x0, y0, x1, y1 = box
    C = cam.centre
    d = _pixel_rays(cam, box)
    oc = C - S
    b = d @ oc
    cc = oc @ oc - R * R
    disc = b * b - cc
    closest = np.sqrt(np.maximum(oc @ oc - b * b, 0))
    px_size = np.sqrt(max(cc, 1e-9)) / cam.f  # metres per pixel at the ball
    cover = np.clip((R - closest) / px_size + 0.5, 0, 1)
    t_hit = -b - np.sqrt(np.maximum(disc, 0))
    # where the ray grazes the rim, use the closest point so the edge colour is defined
    P = C + d * np.where(disc > 0, t_hit, -b)[..., None]
    N = P - S
    N /= np.linalg.norm(N, axis=-1, keepdims=True)
    # occlusion by the rail and cushion tops (the plane z = cushion_height outside the noses)
    h = params.camera.cushion_height
    L, W = params.table.length, params.table.width
    t_top = (h - C[2]) / np.where(np.abs(d[..., 2]) > 1e-9, d[..., 2], 1e-9)
    Q = C + d * t_top[..., None]
    off_bed = (Q[..., 0] < 0) | (Q[..., 0] > L) | (Q[..., 1] < 0) | (Q[..., 1] > W)
    cover = np.where(off_bed & (t_top > 0) & (t_top < t_hit), 0.0, cover)

    local = N @ rot.T
    paint = np.array(BALL_PAINT[8 if n == 8 else (n - 8 if n > 8 else n)], float)
    col = np.broadcast_to(paint, N.shape).copy()
    white = np.array(BALL_WHITE, float)
    if n > 8:
        col[np.abs(local[..., 2]) >= STRIPE_HALF] = white
    if n != 0:
        for sign in (1.0, -1.0):
            cosang = sign * local[..., 0]
            disc_mask = cosang > math.cos(NUMBER_DISC)
            col[disc_mask] = white
            # the printed number: a dark bar and a dot inside the disc
            ink = (cosang > math.cos(NUMBER_DISC * 0.62)) & (np.abs(local[..., 1]) < 0.07)
            col[ink] = (20, 20, 20)
    diffuse = 0.3 + 0.7 * np.clip(N @ lamp, 0, None)
    view = -d
    refl = 2 * (N @ lamp)[..., None] * N - lamp
    spec = np.clip((refl * view).sum(-1), 0, None) ** 60 * 0.9
    rgb = col * diffuse[..., None] + 255 * spec[..., None]
    bgr = np.clip(rgb[..., ::-1], 0, 255)
    patch = img[y0:y1, x0:x1].astype(np.float32)
    a = cover[..., None].astype(np.float32)
    img[y0:y1, x0:x1] = (patch * (1 - a) + bgr * a).astype(np.uint8)


def _cue_stick(img, cam: Pinhole, cue_centre, R, rng) -> None:
    """A cue lying over the table behind the cue ball, tip to butt, drawn on top."""
    angle = rng.uniform(0, 2 * math.pi)
    direction = np.array([math.cos(angle), math.sin(angle), 0.0])
    tip = cue_centre - direction * (R + 0.03)
    tip[2] = R
    butt = tip - direction * 1.45
    butt[2] = 0.12
    steps = np.linspace(0, 1, 12)
    left, right = [], []
    for s in steps:
        p = tip + (butt - tip) * s
        radius = 0.0065 + (0.015 - 0.0065) * s
        c = cam.project(p)
        side = cam.project(p + np.array([-direction[1], direction[0], 0]) * radius) - c
        left.append(c + side)
        right.append(c - side)
    poly = np.array(left + right[::-1])
    cv2.fillPoly(img, [np.round(poly * 16).astype(np.int32)], (120, 170, 205), cv2.LINE_AA, 4)


def _illumination(cam: Pinhole, params: Params, rng, light: float) -> np.ndarray:
    """Per-pixel brightness gain: lamps over the table and vignetting, smooth, full size."""
    small_w, small_h = 128, max(2, round(128 * cam.height / cam.width))
    u, v = np.meshgrid(
        np.linspace(0, cam.width - 1, small_w), np.linspace(0, cam.height - 1, small_h)
    )
    d = cam.rays(np.stack([u, v], -1))
    C = cam.centre
    t = -C[2] / np.where(d[..., 2] < -1e-9, d[..., 2], -1e-9)
    P = C + d * t[..., None]
    L, W = params.table.length, params.table.width
    gain = np.full(u.shape, 0.72)
    for _ in range(rng.integers(1, 4)):
        cx, cy = rng.uniform(0.1, 0.9) * L, rng.uniform(0.2, 0.8) * W
        spread = rng.uniform(0.5, 1.1)
        gain += rng.uniform(0.15, 0.35) * np.exp(
            -((P[..., 0] - cx) ** 2 + (P[..., 1] - cy) ** 2) / (2 * spread**2)
        )
    r2 = ((u - cam.c[0]) ** 2 + (v - cam.c[1]) ** 2) / (cam.c**2).sum()
    gain *= 1 - 0.18 * r2
    gain *= light
    return cv2.resize(gain.astype(np.float32), (cam.width, cam.height), cv2.INTER_LINEAR)
