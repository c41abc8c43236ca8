"""Dense clusters (``vision.cluster``): a rack's balls placed together on their lattice, the
lattice found among fits that include circles across two balls, scattered balls untouched, and
the racked real photo (skipped where ``shared/data/real-photos`` is not beside the checkout)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from physics.layouts import rack
from physics.params import Params
from vision import cluster
from vision.balls import BallFit
from vision.bench_real import default_photos, match
from vision.pipeline import decode_image, detect
from vision.real_labels import load
from vision.synthetic import render

PARAMS = Params()
R = PARAMS.ball.radius
WIDTH, HEIGHT = 2400, 1800  # the rack's balls about 20 px across their radius at 35°
RACK_RECALL = 1.0  # every racked ball (and the cue ball) found in a render
RACK_CENTRE_M = 0.003  # each one's centre against the truth at most
LATTICE_M = 0.002  # a lattice fitted to fits 2 mm off their sites puts its sites this near
PHOTOS = default_photos()
RACKED = "kento_navy_racked.jpg"
REAL_MATCHED = 13  # of its 15 labelled balls, at least (the label of one, the 11, is off its
# ball by 0.7 of its labelled radius: 22 px; the bench matches within 0.6)
REAL_FALSE = 1  # false finds at most (that same ball, seen where it is)


def _fits(points: np.ndarray, support: float = 0.7) -> list[BallFit]:
    return [BallFit(np.asarray(p, float), np.zeros(2), 10.0, np.zeros((4, 2)), support, 1.0)
            for p in points]


@pytest.mark.parametrize("elevation, azimuth, cloth, seed", [
    (35.0, -70.0, "blue", 3),  # before: 14 of 16 found
    (35.0, -115.0, "green", 5),  # before: 12 of 16
])
def test_a_rendered_rack_is_found_whole(elevation, azimuth, cloth, seed):
    """A rack seen low from the side: the balls hide each other's lower halves and one at a time
    the fits slide onto the seams or take two balls' halves; placed together every ball is
    found, each within ``RACK_CENTRE_M``."""
    truth = rack(PARAMS, np.random.default_rng(seed))
    image = render(truth, PARAMS, elevation, azimuth, cloth, seed, WIDTH, HEIGHT, light=1.0,
                   tint=0.04, noise=2.5, jpeg_quality=88)
    found = np.array([f.xy for f in detect(image, PARAMS).fits])
    present = truth[~np.isnan(truth[:, 0])]
    gaps = np.linalg.norm(present[:, None] - found[None], axis=-1)
    nearest = gaps.min(axis=1)
    assert (nearest < RACK_CENTRE_M).mean() >= RACK_RECALL, np.round(nearest * 1000, 1)
    assert len(found) == len(present)


def test_a_ball_against_the_rack_off_its_lattice_stays():
    """The cue ball against the rack's apex ball, 20° off the rack's rows (a third of a radius
    off the lattice's nearest site): the rack's balls placed together do not take its place,
    and every ball (before: 12 of 16) is found within ``RACK_CENTRE_M``."""
    truth = rack(PARAMS, np.random.default_rng(3))
    spots = truth[1:][~np.isnan(truth[1:, 0])]
    apex = spots[np.argmin(spots[:, 0])]  # the rack's ball nearest the head
    away = math.radians(180 - 20)
    truth[0] = apex + (2 * R + 0.0005) * np.array([math.cos(away), math.sin(away)])
    image = render(truth, PARAMS, 35.0, -80.0, "red", 4, WIDTH, HEIGHT, light=1.0, tint=0.04,
                   noise=2.5, jpeg_quality=88)
    found = np.array([f.xy for f in detect(image, PARAMS).fits])
    present = truth[~np.isnan(truth[:, 0])]
    nearest = np.linalg.norm(present[:, None] - found[None], axis=-1).min(axis=1)
    assert (nearest < RACK_CENTRE_M).all() and len(found) == len(present), np.round(
        nearest * 1000, 1)


def test_a_lattice_is_found_among_fits_across_two_balls():
    """``cluster.hypotheses``: fits of a rack seen through a sheared frame (67° between its rows,
    as ``kento_navy_racked``'s), each up to 2 mm off its site, with two circles fitted across
    two balls (midway between two sites): the lattice they seed holds the true fits and not
    the two, and its sites lie within ``LATTICE_M`` of the truth."""
    a = 2 * R * np.array([1.0, 0.0])
    turn = math.radians(67)
    b = 2 * R * 1.03 * np.array([math.cos(turn), math.sin(turn)])
    sites = np.array([[m, k] for k in range(4) for m in range(4 - k)])
    origin = np.array([0.6, 0.4])
    true = origin + sites @ np.array([a, b])
    rng = np.random.default_rng(2)
    seen = true + rng.uniform(-0.002, 0.002, true.shape)
    across = np.array([(true[0] + true[4]) / 2, (true[5] + true[6]) / 2])
    points = np.vstack([seen, across])
    pitch = (2 * R * cluster.PITCH_RANGE[0], 2 * R * cluster.PITCH_RANGE[1])
    seeds = cluster.hypotheses(points, np.full(len(points), 0.7), pitch, cluster.ON_SITE * R)
    o, axes, given = seeds[0]
    assert len(given) == len(sites)  # the ten on it, the two across balls not
    placed = cluster.site_points(sorted(given), o, axes)
    gaps = np.linalg.norm(placed[:, None] - true[None], axis=-1).min(axis=1)
    assert gaps.max() < LATTICE_M, gaps


def test_only_dense_clusters_are_touched():
    """``cluster.dense_clusters``: balls with two neighbours or more within ``NEIGHBOUR`` radii;
    a pair touching, or balls a little apart, are none, and ``refine_clusters`` leaves a table
    without a dense cluster as it is (it never looks at the photo)."""
    pair = [(0.5, 0.5), (0.5 + 2 * R, 0.5)]
    apart = [(1.0, 0.3), (1.0 + 2.4 * R, 0.3), (1.0 + 1.2 * R, 0.3 + 2.4 * R)]
    triangle = [(1.5, 0.7), (1.5 + 2 * R, 0.7), (1.5 + R, 0.7 + math.sqrt(3) * R)]
    reach = cluster.NEIGHBOUR * R
    assert cluster.dense_clusters(np.array(pair + apart), reach) == []
    (members,) = cluster.dense_clusters(np.array(pair + apart + triangle), reach)
    assert sorted(members) == [5, 6, 7]
    fits = _fits(pair + apart)
    assert cluster.refine_clusters(None, None, PARAMS, fits) == fits


@pytest.mark.skipif(not PHOTOS.is_dir(), reason=f"no real photos at {PHOTOS}")
def test_the_racked_real_photo():
    """``kento_navy_racked``: a wooden triangle of 15 balls on navy cloth, a phone's oblique
    photo of a table cut by the frame (its pose off in tilt: the rack's rows 67° apart in its
    table frame, the balls 0.87 the size it predicts). Before: 12 found, 8 matched."""
    label = load()[RACKED]
    image = decode_image((PHOTOS / RACKED).read_bytes())
    found = detect(image, label.params(PARAMS)).pixels()
    rows, _ = match(np.array([b.px for b in label.balls]), np.array([b.r for b in label.balls]),
                    found)
    assert len(rows) >= REAL_MATCHED and len(found) - len(rows) <= REAL_FALSE, (len(rows),
                                                                              len(found))
