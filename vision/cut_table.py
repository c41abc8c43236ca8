"""A table cut by the photo's edge: its hidden rail placed from the three rails in view.

A phone held close to a table, or low along it, often leaves one end (or one long rail) out of
the picture. The cloth's outline then has three rails and, for its fourth side, the photo's own
border: taken as a rail, it squeezes the whole table into the part in view, and every ball's
expected size and place is wrong.

Three rails of a rectangle and the camera's focal length are enough to place the fourth. The two
rails that run into the border are parallel on the table: they meet in the picture at the
vanishing point ``v1`` of their direction. The rail facing the border is perpendicular to them:
its vanishing point ``v2`` is the point of that line whose ray is orthogonal to ``v1``'s
(``v2 = l_a × (ω v1)``, ``ω = K⁻ᵀK⁻¹``). The two rays give the plane's orientation, so the rails
in view can be measured in true proportion: the corners of the facing rail are one table side
apart, and the hidden rail lies the other side's length away along the parallel rails, in the
proportion ``(L + 2cw) / (W + 2cw)`` or its inverse (the cloth outline, :mod:`vision.table`).
Which one: the part of the parallel rails in view must fit on the table; where both fit, the
one that hides less of the table (the nearer completion) is taken.

The focal length is the phone's usual one (``params.camera.focal_ratio`` of the photo's longer
side); an error in it scales the hidden part, not the part in view, where the balls are.
"""

from __future__ import annotations

import numpy as np

BORDER = 1.5  # search-image px: a side whose two corners lie this near one photo border is it
BORDER_TILT = 0.01  # ... or this share of its length in view (a border side fitted a little askew)
FIT_SLACK = 1.08  # the rails' part in view may exceed the hypothesised side by this share (noise)


def frame_sides(corners: np.ndarray, width: int, height: int) -> list[int]:
    """Indices ``i`` of the outline's sides (corner ``i`` to ``i + 1``) that lie along the
    photo's border (search-image px, ``width`` × ``height``)."""
    out = []
    for i in range(4):
        # judged over the part of the side in the photo: a corner placed past the photo's
        # corner, where a border side meets a rail, drifts off the border by its slight tilt
        a, b = _in_photo(corners[i], corners[(i + 1) % 4], width, height)
        near = max(BORDER, BORDER_TILT * float(np.linalg.norm(b - a)))
        for axis, edge in ((0, 0.0), (0, width - 1.0), (1, 0.0), (1, height - 1.0)):
            if abs(a[axis] - edge) <= near and abs(b[axis] - edge) <= near:
                out.append(i)
                break
    return out


def _in_photo(a: np.ndarray, b: np.ndarray, width: int, height: int):
    """The segment ``a``–``b`` clipped to the photo (``a``, ``b`` where it misses the photo)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    lo, hi = 0.0, 1.0
    for axis, size in ((0, width - 1.0), (1, height - 1.0)):
        if abs(d[axis]) < 1e-12:
            continue
        t0, t1 = sorted(((0.0 - a[axis]) / d[axis], (size - a[axis]) / d[axis]))
        lo, hi = max(lo, t0), min(hi, t1)
    if lo >= hi:
        return a, b
    return a + lo * d, a + hi * d


def _homogeneous(line) -> np.ndarray:
    p, d = line
    return np.cross([p[0], p[1], 1.0], [p[0] + d[0], p[1] + d[1], 1.0])


def complete(lines: list, cut: int, f: float, centre: np.ndarray, sides: tuple[float, float],
             ends: np.ndarray) -> tuple | None:
    """The line (point, unit direction) of the hidden rail in place of side ``cut``, or None
    where the rails in view do not make a rectangle seen through this focal length.

    ``lines`` are the four sides' (point, direction) in full-photo px, side ``i`` from corner
    ``i`` to ``i + 1``; ``f`` the focal length (px), ``centre`` the principal point; ``sides``
    the outline's (length, width) in m; ``ends`` (2, 2) the cut side's two corners in the photo
    (where the parallel rails leave the picture)."""
    a, b, c = (cut + 2) % 4, (cut + 1) % 4, (cut + 3) % 4
    la, lb, lc = (_homogeneous(lines[k]) for k in (a, b, c))
    K = np.array([[f, 0, centre[0]], [0, f, centre[1]], [0, 0, 1.0]])
    K_inv = np.linalg.inv(K)
    omega = K_inv.T @ K_inv
    v1 = np.cross(lb, lc)
    v2 = np.cross(la, omega @ v1)
    r1, r2 = K_inv @ v1, K_inv @ v2
    if np.linalg.norm(r1) < 1e-12 or np.linalg.norm(r2) < 1e-12:
        return None
    r1, r2 = r1 / np.linalg.norm(r1), r2 / np.linalg.norm(r2)
    n = np.cross(r1, r2)

    def to_plane(x):
        ray = K_inv @ np.array([x[0], x[1], 1.0])
        depth = n @ ray
        if abs(depth) < 1e-12:
            return None
        X = ray / depth
        return np.array([X @ r1, X @ r2])

    def to_photo(u):
        X = u[0] * r1 + u[1] * r2 + n
        x = K @ X
        return x[:2] / x[2]

    corner_ab, corner_ac = np.cross(la, lb), np.cross(la, lc)
    if abs(corner_ab[2]) < 1e-12 or abs(corner_ac[2]) < 1e-12:
        return None
    pts = [to_plane(corner_ab[:2] / corner_ab[2]), to_plane(corner_ac[:2] / corner_ac[2])]
    far = [to_plane(e) for e in ends]
    if any(p is None for p in pts + far):
        return None
    span = float(np.linalg.norm(pts[1] - pts[0]))
    if span <= 0:
        return None
    # along the parallel rails, from the facing rail towards the border
    reach = [float((q - pts[0]) @ np.array([1.0, 0.0])) for q in far]
    direction = 1.0 if np.mean(reach) > 0 else -1.0
    seen = max(abs(r) for r in reach) / span
    length, width = sides
    fits = [ratio for ratio in (width / length, length / width) if seen <= FIT_SLACK * ratio]
    if not fits:
        return None
    ratio = min(fits)
    step = np.array([direction * ratio * span, 0.0])
    p, q = to_photo(pts[0] + step), to_photo(pts[1] + step)
    d = q - p
    if not np.isfinite(d).all() or np.linalg.norm(d) < 1e-9:
        return None
    return p, d / np.linalg.norm(d)
