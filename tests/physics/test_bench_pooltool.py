"""The pooltool comparison's figures (first contact, balls pocketed, cue ball at rest) from
given outcomes, and the selfplay world's command-line checks; no pooltool needed."""

import math

import numpy as np
import pytest

from app.cli import main
from physics import bench


class Ours:
    first_contact = np.array([3, 4, 5, 6])
    pocket = np.full((4, 16), -1)
    final = np.zeros((4, 16, 2))


def test_cue_ball_rest_distance_over_shots_with_few_collisions():
    Ours.final[:, 0] = [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5], [0.5, 0.5]]
    ref = {
        "first_contact": [3, 4, 5, -2],  # the last shot pooltool raised on
        "pocketed": [[], [], [], []],
        "collisions": [2, 3, 9, 1],  # the third has too many collisions
        "cue_final": [[0.5, 0.53], None, [0.9, 0.9], [0.5, 0.5]],  # the second: cue pocketed
    }
    agree = bench.compare(Ours, ref, np.arange(4))
    assert agree["shots"] == 3 and agree["first_contact_agree"] == 1.0
    assert agree["few_collision_shots"] == 1
    assert agree["cue_rest_median_m"] == pytest.approx(0.03)
    pooled = bench.pooled({"16": {"pooltool": agree}, "2": {"pooltool": agree}})
    assert pooled["shots"] == 6 and pooled["few_collision_shots"] == 2
    assert pooled["cue_rest_median_m"] == pytest.approx(0.03)


def test_no_shot_with_few_collisions_gives_no_distance():
    ref = {"first_contact": [3], "pocketed": [[]], "collisions": [7], "cue_final": [[0, 0]]}
    agree = bench.compare(Ours, ref, np.arange(1))
    assert agree["few_collision_shots"] == 0 and math.isnan(agree["cue_rest_median_m"])


def test_selfplay_world_pooltool_needs_its_interpreter(capsys):
    assert main(["selfplay", "--racks", "1", "--world", "pooltool"]) == 2
    err = capsys.readouterr().err
    assert "needs pooltool" in err and "hint:" in err
    assert main(["selfplay", "--racks", "1", "--world", "pooltool", "--pooltool", "x",
                 "--model-error", "0.1"]) == 2  # fmt: skip
    assert "--model-error" in capsys.readouterr().err
