"""A table cut by the photo's edge (vision.cut_table): the hidden rail placed from the three in
view, against the exact projection of a camera that sees the whole outline."""

from __future__ import annotations

import numpy as np
import pytest

from physics.params import Params
from vision.camera import phone_pose, prior_focal
from vision.cut_table import complete, frame_sides
from vision.table import outline_points

WIDTH, HEIGHT = 1600, 1200
HIDDEN_TOLERANCE = 0.01  # share of the outline's diagonal a placed hidden corner may be off


def _view(elevation: float, azimuth: float):
    params = Params()
    outline = outline_points(params)
    corners3 = np.column_stack([outline, np.full(4, params.camera.cushion_height)])
    f = prior_focal(params.camera.focal_ratio, WIDTH, HEIGHT)
    cam = phone_pose(corners3, np.array([params.table.length / 2, params.table.width / 2, 0.0]),
                     elevation, azimuth, f, WIDTH, HEIGHT)
    px = cam.project(corners3)
    lines = []
    for i in range(4):
        d = px[(i + 1) % 4] - px[i]
        lines.append((px[i], d / np.linalg.norm(d)))
    sides = (float(outline[1, 0] - outline[0, 0]), float(outline[3, 1] - outline[0, 1]))
    return cam, px, lines, sides, f


def _distance_to_line(p, line) -> float:
    q, d = line
    n = np.array([-d[1], d[0]])
    return abs(float((np.asarray(p) - q) @ n))


@pytest.mark.parametrize("elevation, azimuth, cut", [(40, -90, 1), (55, -70, 3), (35, -110, 2)])
def test_the_hidden_rail_is_placed_where_the_camera_sees_it(elevation, azimuth, cut):
    """The side ``cut`` is replaced by a frame line part-way along the two rails that run into
    it; the completed line passes through the two true corners of that side."""
    cam, px, lines, sides, f = _view(elevation, azimuth)
    a0, a1 = px[(cut + 3) % 4], px[(cut + 2) % 4]  # the facing rail's corners ...
    e0, e1 = px[cut], px[(cut + 1) % 4]  # ... and the cut side's
    ends = np.array([a1 + 0.6 * (e0 - a1), a0 + 0.6 * (e1 - a0)])  # where the frame cuts
    frame = ends[1] - ends[0]
    cut_lines = list(lines)
    cut_lines[cut] = (ends[0], frame / np.linalg.norm(frame))
    hidden = complete(cut_lines, cut, f, cam.c, sides, ends)
    assert hidden is not None
    diag = float(np.linalg.norm(px[2] - px[0]))
    for corner in (e0, e1):
        assert _distance_to_line(corner, hidden) <= HIDDEN_TOLERANCE * diag, (corner, hidden)


def test_frame_sides_are_those_along_the_photo_border():
    corners = np.array([[10.0, 400.0], [639.0, 420.0], [639.0, 60.0], [80.0, 50.0]])
    assert frame_sides(corners, 640, 480) == [1]
    assert frame_sides(corners + [-5.0, 0.0], 640, 480) == []


def _radii(cam, pixels, R):
    """Mean outline radius (px) of a ball seen at each of ``pixels`` by ``cam``."""
    from vision.balls import _silhouettes, _to_plane_many

    xy = _to_plane_many(np.linalg.inv(cam.plane_homography(R)), pixels)
    sil, centre = _silhouettes(cam, np.column_stack([xy, np.full(len(xy), R)]), R)
    return np.linalg.norm(sil - centre[:, None], axis=-1).mean(axis=1), xy


@pytest.mark.parametrize("true_elevation, assumed_elevation", [(63, 45), (35, 50), (50, 50)])
def test_the_size_field_follows_a_pose_whose_tilt_is_wrong(true_elevation, assumed_elevation):
    """A pose whose tilt is wrong (a cut table's hidden rails placed from the rails in view)
    predicts the balls too small at one end of the photo and too large at the other: the size
    field fitted to the true sizes of 8 balls spread over the photo predicts every other ball's
    size within 2 %, where a single factor is up to tens of percent off; with the right tilt
    the field is 1."""
    from vision.balls import fit_field

    params = Params()
    R = params.ball.radius
    outline = outline_points(params)
    corners3 = np.column_stack([outline, np.full(4, params.camera.cushion_height)])
    centre = np.array([params.table.length / 2, params.table.width / 2])
    f = prior_focal(params.camera.focal_ratio, WIDTH, HEIGHT)
    true = phone_pose(corners3, np.r_[centre, 0.0], true_elevation, -90, f, WIDTH, HEIGHT)
    assumed = phone_pose(corners3, np.r_[centre, 0.0], assumed_elevation, -90, f, WIDTH, HEIGHT,
                         fill=0.75)
    rng = np.random.default_rng(3)
    pixels = rng.uniform([0.15 * WIDTH, 0.2 * HEIGHT], [0.85 * WIDTH, 0.8 * HEIGHT], (40, 2))
    r_true, _ = _radii(true, pixels, R)
    r_pred, xy = _radii(assumed, pixels, R)
    ratio = r_true / r_pred
    field = fit_field(assumed, pixels[:8], ratio[:8], R, centre)
    assert field is not None
    assert np.abs(field.at(xy, R) / ratio - 1).max() < 0.02
    if true_elevation == assumed_elevation:  # only the distance is off: one factor, no tilt
        assert abs(field.c / np.median(ratio) - 1) < 0.01
        assert abs(field.a) < 0.01 and abs(field.b) < 0.01
    else:
        assert ratio.max() / ratio.min() > 1.2  # no one factor fits these
    # an outlier (a ball fitted to a wrong outline) does not move the field
    bent = ratio[:9].copy()
    bent[0] *= 1.4
    field = fit_field(assumed, pixels[:9], bent, R, centre)
    assert np.abs(field.at(xy[1:], R) / ratio[1:] - 1).max() < 0.02
    # balls on one line fix no tilt across it
    line = np.column_stack([np.linspace(200, 1400, 8), np.full(8, 600.0)])
    assert fit_field(assumed, line, np.ones(8), R, centre) is None


def test_an_outline_side_on_the_photos_border_leaves_the_table_open_there():
    """Sides in table order (0 the rail ``y = 0``, 1 ``x = L``, 2 ``y = W``, 3 ``x = 0``): an
    open side lifts that bound only, and a ball fitted past it is clamped onto its cushion line
    (flagged), where past a rail it would be no ball."""
    from vision import balls

    lo, hi = np.array([0.1, 0.1]), np.array([2.0, 1.0])
    assert balls._open(lo, hi, (1, 3)) == (pytest.approx([-np.inf, 0.1]),
                                           pytest.approx([np.inf, 1.0]))
    assert balls._open(lo, hi, (0, 2)) == (pytest.approx([0.1, -np.inf]),
                                           pytest.approx([2.0, np.inf]))
    assert balls._open(lo, hi, ()) == (pytest.approx(lo), pytest.approx(hi))
    # a ball at (0.5, 0.5) seen through a frame shifted 0.52 m along x: at x = -0.02
    from vision.camera import Pinhole
    from vision.synthetic import render_scene

    params = Params()
    R = params.ball.radius
    state = np.full((16, 2), np.nan)
    state[3] = (0.5, 0.5)
    image, cam = render_scene(state, params, 60, -90, "green", 4, 1600, 1200, jitter=False)
    shifted = Pinhole(cam.f, cam.c, cam.R, cam.t + cam.R @ np.array([0.52, 0.0, 0.0]),
                      cam.width, cam.height)
    start = np.array([[-0.02, 0.5]])
    assert balls.fit_balls(image, shifted, start, params)[0] is None  # past the rail: no ball
    fit = balls.fit_balls(image, shifted, start, params, open_sides=(3,))[0]
    assert fit is not None and fit.clamped
    assert fit.xy == pytest.approx([R, 0.5], abs=0.003)
    assert np.linalg.norm(fit.pixel - cam.project(np.array([0.5, 0.5, R]))) < 1.0
