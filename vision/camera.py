"""The pinhole camera shared by the synthetic camera and the vision stage.

A :class:`Pinhole` maps table-frame points (metres, ``z`` up, DESIGN.md) to image pixels:
``x_cam = R @ X + t``, ``pixel = K @ x_cam / z_cam`` with camera axes x right, y down, z forward.
``K`` has square pixels, one focal length ``f`` (pixels) and the principal point ``c``.

Decisions the design leaves open:
- A phone is placed by elevation (angle of its line of sight above the cloth plane) and azimuth
  (direction from the table centre to the camera, counter-clockwise from ``+x``); the default
  azimuth −90° puts the camera on the ``y < 0`` side, so the rail ``y = 0`` is at the bottom of
  the picture and ``x`` runs to the right — the convention the table finder uses to pick which
  corner is the origin of a symmetric table.
- Seen from a photo alone, the focal length is estimated from the table's rectangle
  (:func:`pose_from_homography`); where the view is too close to top-down for that to be well
  conditioned, the typical phone focal length is used (:func:`prior_focal`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TOP_DOWN_LIMIT_DEG = 72.0  # above this elevation the focal length is not observable: use prior
FOCAL_PLAUSIBLE = (0.55, 1.8)  # estimated focal / prior focal accepted range


def prior_focal(focal_ratio: float, width: int, height: int) -> float:
    """A phone's usual focal length (px): ``focal_ratio`` of the photo's longer side (a lens's
    focal length is a share of the sensor's long side, a portrait photo is the same sensor
    turned)."""
    return float(focal_ratio) * max(int(width), int(height))


@dataclass(frozen=True)
class Pinhole:
    """A calibrated camera: ``f`` focal (px), ``c`` (2,) principal point, ``R`` (3, 3),
    ``t`` (3,)."""

    f: float
    c: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.f, 0, self.c[0]], [0, self.f, self.c[1]], [0, 0, 1.0]])

    @property
    def centre(self) -> np.ndarray:
        """Camera position in the table frame, (3,) m."""
        return -self.R.T @ self.t

    @property
    def elevation_deg(self) -> float:
        """Angle of the optical axis below the horizontal (90 = straight down)."""
        forward = self.R[2]
        return math.degrees(math.asin(max(-1.0, min(1.0, -forward[2]))))

    def project(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) table-frame points → (..., 2) pixels."""
        p = np.asarray(points, float)
        cam = p @ self.R.T + self.t
        return cam[..., :2] / cam[..., 2:3] * self.f + self.c

    def depth(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, float)
        return (p @ self.R.T + self.t)[..., 2]

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """(..., 2) pixels → (..., 3) unit ray directions in the table frame."""
        px = np.asarray(pixels, float)
        d = np.concatenate([(px - self.c) / self.f, np.ones(px.shape[:-1] + (1,))], axis=-1)
        d = d @ self.R  # camera → world: R.T @ d, batched
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def plane_homography(self, z: float) -> np.ndarray:
        """3×3 H mapping table points ``(x, y, 1)`` of the plane at height ``z`` to pixels."""
        M = np.column_stack([self.R[:, 0], self.R[:, 1], self.R[:, 2] * z + self.t])
        H = self.K @ M
        return H / H[2, 2]


def look_at(eye, target, up, f: float, width: int, height: int, roll_deg: float = 0.0) -> Pinhole:
    """Camera at ``eye`` looking at ``target``; ``up`` is the world direction shown upwards."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    if roll_deg:
        a = math.radians(roll_deg)
        right, down = (
            math.cos(a) * right + math.sin(a) * down,
            -math.sin(a) * right + math.cos(a) * down,
        )
    R = np.stack([right, down, forward])
    c = np.array([(width - 1) / 2, (height - 1) / 2])
    return Pinhole(float(f), c, R, -R @ eye, int(width), int(height))


def phone_pose(
    outline: np.ndarray,
    target: np.ndarray,
    elevation_deg: float,
    azimuth_deg: float,
    f: float,
    width: int,
    height: int,
    fill: float = 0.9,
    roll_deg: float = 0.0,
) -> Pinhole:
    """A camera at the given elevation/azimuth around ``target``, as far away as makes the
    ``outline`` points (N, 3) fill ``fill`` of the frame (the user frames the table)."""
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    towards_camera = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    away = -np.array([math.cos(a), math.sin(a), 0.0])
    up = math.cos(e) * np.array([0, 0, 1.0]) + math.sin(e) * away
    lo, hi = 0.3, 30.0
    for _ in range(40):
        dist = math.sqrt(lo * hi)
        cam = look_at(target + dist * towards_camera, target, up, f, width, height, roll_deg)
        px = cam.project(outline)
        ok = (cam.depth(outline) > 0).all()
        span = np.maximum(np.abs(px - cam.c).max(axis=0) / cam.c, 0)
        if ok and span.max() <= fill:
            hi = dist
        else:
            lo = dist
    return look_at(target + hi * towards_camera, target, up, f, width, height, roll_deg)


def pose_from_homography(
    H: np.ndarray, width: int, height: int, f_prior: float, plane_z: float = 0.0
) -> Pinhole:
    """Camera pose from ``H`` mapping points ``(x, y)`` of the plane ``z = plane_z`` to pixels.

    The principal point is the image centre. ``f`` is solved from the two constraints a
    rectangle gives (its sides are orthogonal and of the metric lengths ``H`` was fitted to);
    near top-down views, or where the estimate is implausible, ``f_prior`` is used.
    """
    c = np.array([(width - 1) / 2, (height - 1) / 2])
    T = np.array([[1, 0, -c[0]], [0, 1, -c[1]], [0, 0, 1.0]])
    Hc = T @ H
    Hc = Hc / np.linalg.norm(Hc[:, :2])
    f = f_prior
    cam = _decompose(Hc, f_prior, c, width, height, plane_z)
    if cam.elevation_deg < TOP_DOWN_LIMIT_DEG:
        f_est = estimate_focal(Hc)
        if f_est is not None and FOCAL_PLAUSIBLE[0] <= f_est / f_prior <= FOCAL_PLAUSIBLE[1]:
            f = f_est
            cam = _decompose(Hc, f, c, width, height, plane_z)
    return cam


def estimate_focal(Hc: np.ndarray) -> float | None:
    """Focal length (px) from a centred plane homography, or None where unobservable."""
    h = Hc
    # Orthogonality and equal norm of K^-1 h1, K^-1 h2: each  a * (1/f^2) + b = 0.
    a1 = h[0, 0] * h[0, 1] + h[1, 0] * h[1, 1]
    b1 = h[2, 0] * h[2, 1]
    a2 = h[0, 0] ** 2 + h[1, 0] ** 2 - h[0, 1] ** 2 - h[1, 1] ** 2
    b2 = h[2, 0] ** 2 - h[2, 1] ** 2
    denom = a1 * a1 + a2 * a2
    if denom <= 0:
        return None
    inv_f2 = -(a1 * b1 + a2 * b2) / denom
    if not inv_f2 > 0:
        return None
    return float(1 / math.sqrt(inv_f2))


def _decompose(Hc, f, c, width, height, plane_z) -> Pinhole:
    M = np.diag([1 / f, 1 / f, 1.0]) @ Hc
    lam = 2.0 / (np.linalg.norm(M[:, 0]) + np.linalg.norm(M[:, 1]))
    if M[2, 2] < 0:  # the plane's origin must lie in front of the camera
        lam = -lam
    r1, r2, t = lam * M[:, 0], lam * M[:, 1], lam * M[:, 2]
    r3 = np.cross(r1, r2)
    U, _, Vt = np.linalg.svd(np.column_stack([r1, r2, r3]))
    R = U @ Vt
    # the plane's frame sits at height plane_z: X_plane = X_world - (0, 0, plane_z)
    t = t - R[:, 2] * plane_z
    return Pinhole(float(f), c, R, t, int(width), int(height))
