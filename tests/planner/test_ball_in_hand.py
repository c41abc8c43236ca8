"""Ball in hand: the placement search (physics.planner.ball_in_hand_stage) returns a free spot
on the cloth (behind the head string when asked), and the plan from it is at least as good as
the plan from a fixed spot; whole games through self-play."""

from __future__ import annotations

import numpy as np
import pytest

from physics import geometry, layouts, table_state
from physics.errors import BadInput
from physics.params import Params
from physics.planner import placements, plan

FAST = {"angle_step_deg": 30.0, "robust_top": 2, "robust_samples": 4, "alternatives": 1}
SCORE_SLACK = 1e-9  # the placed plan's expected score may not be below the fixed spot's


@pytest.fixture(scope="module")
def params():
    return Params().with_values({"planner": FAST})


@pytest.fixture(scope="module")
def layout(params):
    return layouts.mid_game_layout(params, np.random.default_rng(3))


def assert_free(balls, spot, params):
    R = params.ball.radius
    others = balls[1:][~np.isnan(balls[1:, 0])]
    assert np.linalg.norm(others - spot, axis=1).min() > 2 * R, "overlaps a ball"
    assert R <= spot[0] <= params.table.length - R and R <= spot[1] <= params.table.width - R
    assert geometry.table_geometry(params).in_pocket(*spot) < 0


def test_placements_are_free_and_kitchen_is_behind_the_head_string(params, layout):
    spots = placements(layout, params)
    assert len(spots) > 100
    for spot in spots[:: max(1, len(spots) // 50)]:
        assert_free(layout, spot, params)
    kitchen = placements(layout, params, kitchen=True)
    assert len(kitchen) and (kitchen[:, 0] <= params.table.length / 4 + 1e-9).all()


def test_ball_in_hand_plan_beats_a_fixed_spot(params, layout):
    placed = plan(layout, "solids", params, paths=False, ball_in_hand=True)
    assert placed.place is not None and placed.shot is not None
    spot = np.array(placed.place)
    assert_free(layout, spot, params)
    assert np.allclose(placed.balls[0], spot)
    table_state.validate(placed.balls, params)
    fixed = plan(layout, "solids", params, paths=False)  # the cue ball where it lies
    assert placed.score >= fixed.score - SCORE_SLACK, (placed.score, fixed.score)
    assert placed.to_json()["place"] == placed.place
    assert placed.to_json()["placement"]["simulated"] >= 1


def test_ball_in_hand_in_the_kitchen_with_no_cue_ball(params, layout):
    balls = layout.copy()
    balls[0] = np.nan  # scratched: the cue ball is in the hand
    placed = plan(balls, "solids", params, paths=False, ball_in_hand=True, kitchen=True)
    assert placed.place[0] <= params.table.length / 4 + 1e-9
    assert_free(layout, np.array(placed.place), params)


def test_called_pocket_on_the_eight(params):
    balls = np.full((16, 2), np.nan)
    balls[0], balls[8] = (1.2, 0.3), (1.6, 0.15)  # the eight near pocket 2
    p = plan(balls, "solids", params, paths=False)
    assert p.on_eight
    pocketed = dict(map(tuple, p.predicted["pocketed"]))
    assert p.to_json()["called_pocket"] == pocketed.get(8)
    assert p.to_json()["called_pocket"] is not None


def test_whole_games_against_the_baseline(params):
    from physics import selfplay

    figures = selfplay.run_games(1, 0, params, "baseline")
    assert figures["games"] == 1 and figures["abandoned"] == 0
    assert figures["won_games"] + figures["lost_games"] == 1
    assert figures["robot"]["shots"] > 0 and figures["opponent_side"]["broke"] == 0
    for side in (figures["robot"], figures["opponent_side"]):
        # every shot but the break is a pot attempt or a safety; successes among the attempts
        assert side["pot_attempts"] + side["safeties"] <= side["shots"]
        assert 0.0 <= side["pot_success"] <= 1.0 and 0.0 <= side["scratches_per_shot"] <= 1.0
    robot = figures["robot"]
    assert robot["pot_attempts"] > 0 and 0.0 < robot["predicted_pot_success"] <= 1.0
    assert figures["opponent_side"]["predicted_pot_success"] is None  # the baseline predicts none
    with pytest.raises(BadInput, match="unknown opponent"):
        selfplay.run_games(1, 0, params, "nobody")


def test_selfplay_games_refuses_a_negative_count(capsys):
    from app.cli import main

    assert main(["selfplay", "--games", "-1"]) == 2
    assert "--games" in capsys.readouterr().err


def test_bench_ball_in_hand_prints_both_rates(params):
    from physics import bench_ball_in_hand

    figures = bench_ball_in_hand.run(2, 0, params, draws=2)
    for side in ("placed", "where_it_lies"):
        assert 0.0 <= figures[side]["potted"] <= 1.0
        assert figures[side]["no_shot"] <= 2
    assert figures["target_met"] == (figures["placed"]["potted"] >= 0.9)
    kitchen = bench_ball_in_hand.run(1, 0, params, draws=1, kitchen=True)
    assert kitchen["kitchen"] and 0.0 <= kitchen["placed"]["potted"] <= 1.0


def test_bench_ball_in_hand_refuses_no_layouts(capsys):
    from app.cli import main

    assert main(["bench", "ball-in-hand", "--layouts", "0"]) == 2
    assert "--layouts" in capsys.readouterr().err


def test_no_straight_pot_anywhere_places_at_the_head_spot(params, layout, monkeypatch):
    """With no straight pot from any placement, the cue ball goes on the head spot's nearest
    free point (not the search grid's first spot, a corner where the striker may not fit)."""
    from physics import planner, position

    real = position.pot_chances

    def nothing(tables, mask, p):
        chance, angle = real(tables, mask, p)
        return np.zeros_like(chance), angle

    monkeypatch.setattr(position, "pot_chances", nothing)
    table = planner._table(layout, "solids", params, None)
    placed = planner.ball_in_hand_stage(table, params)
    others = layout.copy()
    others[0] = np.nan
    expected = layouts.free_spot(others, layouts.head_spot(params), params)
    assert np.allclose(placed.spot, expected) and placed.simulated == 0
