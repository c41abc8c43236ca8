"""The table finder's outline under what a photo varies and the table does not: the photo
mirrored, a rail the cloth's region bends, a side fitted along the photo's border a little askew,
and a hidden rail placed past all sense."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import vision.table
from physics.params import Params
from vision.cut_table import frame_sides
from vision.synthetic import render_scene
from vision.table import _quad, find_table

CORNER_PX = 2.5  # a quadrilateral's corner within this of the true rails' intersection


def _bent_table(width=640, height=360):
    """A cloth mask whose top rail the region bends 6° half-way (a cushion's shade, a lens) and
    its four true corners (the top rail's line: its longer, left piece)."""
    corners = np.array([[60.0, 50.0], [580.0, 50.0], [600.0, 320.0], [40.0, 300.0]])
    bend = np.array([320.0, 50.0])
    dip = bend + np.array([260.0, 260.0 * np.tan(np.radians(6.0))])  # the right piece, bent
    poly = np.array([corners[0], bend, dip, corners[2], corners[3]])
    mask = np.zeros((height, width), np.uint8)
    cv2.fillPoly(mask, [np.round(poly).astype(np.int32)], 1)
    # the true top-right corner: the left piece's line met by the right rail (dip to corner 2)
    d = corners[2] - dip
    t = (50.0 - dip[1]) / d[1]
    truth = np.array([corners[0], dip + t * d, corners[2], corners[3]])
    return mask, truth


def _matched(quad, truth) -> float:
    """The largest corner distance, over the quadrilateral's four rotations and two directions."""
    return min(np.linalg.norm(np.roll(q, -k, axis=0) - truth, axis=1).max()
               for q in (quad, quad[::-1]) for k in range(4))


def test_a_bent_rail_is_one_side_in_the_photo_and_in_its_mirror():
    mask, truth = _bent_table()
    width = mask.shape[1]
    assert _matched(_quad(mask), truth) < CORNER_PX
    mirrored = truth * [-1, 1] + [width - 1, 0]
    assert _matched(_quad(np.ascontiguousarray(mask[:, ::-1])), mirrored) < CORNER_PX


def test_a_border_side_fitted_a_little_askew_is_still_the_border():
    """The side along the right border, its lower corner placed past the photo's corner where it
    meets the bottom rail, 3 px off the border there (a 0.5° tilt): it is the border."""
    corners = np.array([[10.0, 400.0], [635.5, 520.0], [639.0, 60.0], [80.0, 50.0]])
    assert frame_sides(corners, 640, 480) == [1]
    assert frame_sides(corners + [-8.0, 0.0], 640, 480) == []  # a rail 8 px inside: no border


def test_a_hidden_rail_placed_past_all_sense_leaves_the_border_side_open(monkeypatch):
    """A table cut by the photo's edge whose hidden rail would be placed far past the photo
    (rails in view nearly parallel put its vanishing point anywhere): the photo is not refused;
    the border side stays the photo's border, with its warning."""
    params = Params()
    state = np.full((16, 2), np.nan)
    state[0] = (0.4, 0.5)
    image, _ = render_scene(state, params, 90, -90, "green", 3, 1600, 1200, jitter=False)
    cut = np.ascontiguousarray(image[:, :1150])  # the table's right end out of the picture
    assert len(find_table(cut, params).border_sides) == 0  # completed: the hidden rail placed
    monkeypatch.setattr(vision.table, "complete",
                        lambda lines, k, *a: (np.array([1e6, 0.0]), np.array([0.6, 0.8])))
    view = find_table(cut, params)
    assert len(view.border_sides) == 1
    assert not any("hidden rail" in w for w in view.warnings)
    assert any("edge cuts the table" in w for w in view.warnings)


@pytest.mark.parametrize("gains", [(1.0, 1.0, 1.0), (1.12, 1.0, 0.88), (0.88, 1.0, 1.12)])
def test_a_tan_cloth_inside_wooden_rails_under_any_white_balance(gains):
    """A tan cloth of little colour inside wooden rails of its hue (and more saturated), seen
    from above, under a neutral, a cooler and a warmer light (blue and red 12 % apart): the
    outline is the cloth's, not the rails'."""
    from vision.table import outline_points

    params = Params()
    state = np.full((16, 2), np.nan)
    state[[0, 3, 9]] = [(0.4, 0.5), (1.2, 0.3), (1.8, 0.8)]
    image, cam = render_scene(state, params, 90, -90, "170,160,135", 5, 1600, 1200,
                              jitter=False)
    shifted = np.clip(image * np.array(gains, np.float32), 0, 255).astype(np.uint8)
    outline = outline_points(params)
    truth = cam.project(np.column_stack([outline, np.full(4, params.camera.cushion_height)]))
    assert _matched(find_table(shifted, params).corners, truth) < CORNER_PX
