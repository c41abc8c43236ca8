"""Radial distortion (vision.lens): the model's two directions agree, a barrel distortion put
on a render is found from the rails and removed, and a photo through a distortion-free lens is
left as it is."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from physics.params import Params
from vision.lens import Lens
from vision.pipeline import detect
from vision.synthetic import render

K_TOLERANCE = 0.02  # the division-model k found, against the one applied
POSITION_TOLERANCE = 0.004  # m: the balls of the undistorted reading, against the truth
PIXEL_TOLERANCE = 1e-6  # px: distort ∘ undistort


def through_lens(image: np.ndarray, k: float) -> np.ndarray:
    """The photo a lens of division ``k`` would have taken of what the pinhole saw."""
    h, w = image.shape[:2]
    lens = Lens(k, w, h)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    src = lens.undistort_points(np.stack([xs, ys], -1).reshape(-1, 2)).reshape(h, w, 2)
    src = src.astype(np.float32)
    return cv2.remap(image, src[..., 0], src[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def few_balls():
    balls = np.full((16, 2), np.nan)
    balls[0], balls[3], balls[9], balls[8] = (0.4, 0.3), (1.3, 0.6), (1.6, 0.2), (0.9, 0.75)
    return balls


def test_the_model_inverts():
    lens = Lens(-0.2, 1600, 1200)
    pts = np.array([[0, 0], [1599, 1199], [800, 10], [123.4, 987.6]], float)
    assert np.abs(lens.distort(lens.undistort_points(pts)) - pts).max() < PIXEL_TOLERANCE
    r = np.linalg.norm(lens.undistort_points(pts) - lens.centre, axis=1)
    assert (r >= np.linalg.norm(pts - lens.centre, axis=1) - 1e-9).all()  # barrel: outwards


@pytest.mark.parametrize("k", [-0.08, -0.15])
def test_a_wide_lens_is_found_and_removed(k):
    params = Params()
    balls = few_balls()
    photo = through_lens(render(balls, params, 70, -90, "green", 3, 1600, 1200), k)
    found = detect(photo, params)
    assert found.lens is not None, found.warnings
    assert abs(found.lens.k - k) < K_TOLERANCE
    assert any("lens bends the rails" in w for w in found.warnings)
    present = ~np.isnan(balls[:, 0])
    err = np.linalg.norm(found.balls[present] - balls[present], axis=1)
    assert err.max() < POSITION_TOLERANCE, err
    # the outline and the balls are reported in the photo's own (distorted) pixels
    for f in found.fits:
        assert 0 <= f.pixel[0] < 1600 and 0 <= f.pixel[1] < 1200


def test_a_straight_lens_is_left_alone():
    params = Params()
    found = detect(render(few_balls(), params, 70, -90, "green", 3, 1600, 1200), params)
    assert found.lens is None
    assert not any("lens" in w for w in found.warnings)
