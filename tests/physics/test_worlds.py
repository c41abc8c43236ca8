"""Worlds shots are really played in: poolbot's simulator, and pooltool through one long-lived
process (skipped where pooltool's interpreter is absent)."""

import math
import os
from pathlib import Path

import numpy as np
import pytest

from physics import worlds
from physics.errors import BadInput
from physics.params import Params

POOLTOOL = Path(os.environ.get("POOLBOT_POOLTOOL_PYTHON", "/work/.venv-pooltool/bin/python"))


def straight_pot(params):
    """Cue ball, object ball 1 and corner pocket 2 (L, 0) on one diagonal line."""
    L = params.table.length
    balls = np.full((16, 2), np.nan)
    balls[1] = [L - 0.3, 0.3]
    balls[0] = [L - 0.6, 0.6]
    return balls, -math.pi / 4


def test_a_ball_past_poolbots_drop_line_is_set_back_in_front_of_it_and_the_jaws_are_kept():
    from physics.geometry import table_geometry

    p = Params()
    g = table_geometry(p)
    L, W = p.table.length, p.table.width
    for q in range(6):  # a centre 5 mm behind each drop line, on the pocket's axis
        behind = g.aims[q] + (g.depths[q] + 0.005) * g.aim_normals[q]
        assert g.in_pocket(*behind) == q
        back = worlds.on_table_side(behind, p)
        assert g.in_pocket(*back) == -1
        depth, _ = g._frame(*back)
        assert depth[q] == pytest.approx(g.depths[q] - worlds.DROP_MARGIN, abs=1e-12)
    # In the jaws (behind the mouth line, in front of the drop line): a valid state, kept.
    jaws = g.aims[0] + 0.5 * g.depths[0] * g.aim_normals[0]
    assert g.in_mouth(*jaws)
    np.testing.assert_array_equal(worlds.on_table_side(jaws, p), jaws)
    inside = np.array([0.5, 0.4])
    np.testing.assert_array_equal(worlds.on_table_side(inside, p), inside)
    assert g.in_pocket(L / 2, W / 2) == -1


def test_world_by_name_and_bad_names():
    p = Params()
    assert worlds.make("poolbot", p).name == "poolbot"
    with pytest.raises(BadInput, match="needs pooltool"):
        worlds.make("pooltool", p)
    with pytest.raises(BadInput, match="unknown world"):
        worlds.make("mars", p)
    with pytest.raises(BadInput, match="could not start"):
        worlds.PooltoolWorld("/nonexistent/python", p)


def test_poolbot_world_is_the_simulator():
    p = Params()
    balls, angle = straight_pot(p)
    out = worlds.play(balls, [angle], [2.0], p)
    assert out.first_contact[0] == 1 and out.pocket[0, 1] == 2


@pytest.mark.skipif(not POOLTOOL.exists(), reason=f"no pooltool interpreter at {POOLTOOL}")
def test_pooltool_world_plays_shots_in_one_process():
    p = Params()
    balls, angle = straight_pot(p)
    with worlds.playing(worlds.make("pooltool", p, str(POOLTOOL))) as world:
        pid = world.proc.pid
        out = worlds.play(balls, [angle, math.pi], [2.0, 0.5], p)  # a pot; a soft miss
        again = worlds.play(balls, [angle], [2.0], p)
        assert world.proc.pid == pid and world.shots == 3
    assert world.proc.poll() is not None  # closed with the block
    assert out.first_contact[0] == 1 and out.pocket[0, 1] == 2 and np.isnan(out.final[0, 1, 0])
    assert out.first_contact[1] == -1 and out.pocket[1].max() == -1
    assert np.isfinite(out.final[1, 0]).all() and again.pocket[0, 1] == 2
