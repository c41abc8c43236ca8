"""The game across turns (physics.match): the break, groups, fouls and ball in hand, the eight,
the real board's inference from table states, the user's corrections."""

from __future__ import annotations

import numpy as np
import pytest

from physics import Params, layouts
from physics.errors import BadInput
from physics.match import Match, Outcome

P = Params()


def table(*ids) -> np.ndarray:
    """A table with the cue ball and balls ``ids`` on free spots of a mid-table row."""
    balls = np.full((16, 2), np.nan)
    balls[0] = [0.4, 0.46]
    for k, b in enumerate(ids):
        balls[b] = [0.6 + 0.07 * k, 0.2 + 0.04 * (k % 3)]
    return balls


def outcome(pocketed=(), first=1, cushion=True, scratch=False) -> Outcome:
    pocket = np.full(16, -1)
    for b in pocketed:
        pocket[b] = 2
    if scratch:
        pocket[0] = 0
    return Outcome(pocket, first, cushion)


def broken(breaker="robot") -> Match:
    m = Match(breaker=breaker)
    m.shot(breaker, table(*range(1, 16)), outcome(first=1), P)
    return m


def test_break_scratch_gives_ball_in_hand_in_the_kitchen():
    m = Match(breaker="robot")
    turn = m.shot("robot", table(*range(1, 16)), outcome(pocketed=[3], scratch=True), P)
    assert turn["foul"] and m.turn == "opponent"
    assert m.ball_in_hand == "opponent" and m.kitchen
    assert m.group == "open"  # the break never assigns the groups


def test_break_pot_keeps_the_table_and_the_turn():
    m = Match(breaker="opponent")
    turn = m.shot("opponent", table(*range(1, 16)), outcome(pocketed=[2, 11]), P)
    assert turn["success"] and m.turn == "opponent" and m.group == "open"
    assert m.ball_in_hand is None


def test_eight_on_the_break_is_respotted_not_the_end():
    m = Match()
    turn = m.shot("robot", table(*range(1, 16)), outcome(pocketed=[8]), P)
    assert turn["respot"] == [8] and not m.over


def test_first_legal_pot_assigns_the_groups():
    m = broken()
    m.shot("robot", table(*range(1, 16)), outcome(pocketed=[12], first=12), P)
    assert m.group == "stripes" and m.group_of("opponent") == "solids" and m.turn == "robot"


def test_opponent_pot_on_open_table_assigns_the_robot_the_other_group():
    m = broken()
    m.shot("robot", table(*range(1, 16)), outcome(first=1), P)  # a miss: the turn passes
    assert m.turn == "opponent"
    m.shot("opponent", table(*range(1, 16)), outcome(pocketed=[3], first=3), P)
    assert m.group == "stripes" and m.turn == "opponent"


def test_wrong_ball_first_is_a_foul_with_ball_in_hand_anywhere():
    m = broken()
    m.set_group("solids")
    turn = m.shot("robot", table(1, 9), outcome(pocketed=[9], first=9), P)
    assert turn["foul"] and m.ball_in_hand == "opponent" and not m.kitchen
    assert m.turn == "opponent"
    m.shot("opponent", table(1, 9), outcome(first=9), P)
    assert m.ball_in_hand is None  # used up by that shot


def test_eight_legally_wins_and_early_eight_loses():
    m = broken()
    m.set_group("solids")
    m.shot("robot", table(8, 9), outcome(pocketed=[8], first=8), P)
    assert m.result == "won" and m.score == {"robot": 1, "opponent": 0}
    m.new_game("opponent")
    m.shot("opponent", table(*range(1, 16)), outcome(first=1), P)
    m.set_group("solids")
    m.set_turn("robot")
    m.shot("robot", table(1, 8, 9), outcome(pocketed=[8], first=1), P)
    assert m.result == "lost" and m.score == {"robot": 1, "opponent": 1} and m.game == 2


def test_eight_with_a_scratch_loses_even_on_it():
    m = broken()
    m.set_group("stripes")
    m.shot("robot", table(8, 1), outcome(pocketed=[8], first=8, scratch=True), P)
    assert m.result == "lost"


def test_opponent_potting_the_eight_early_loses_for_them():
    m = broken()
    m.set_group("solids")
    m.set_turn("opponent")
    m.shot("opponent", table(1, 8, 9), outcome(pocketed=[8], first=9), P)
    assert m.result == "won"


def test_game_over_refuses_more_shots():
    m = broken()
    m.end("won")
    with pytest.raises(BadInput):
        m.shot("robot", table(1), outcome(), P)


def test_observe_splits_robot_and_person_pots_and_assigns_groups():
    m = Match()
    before = table(*range(1, 16))
    m.robot_shot(before, {"predicted": {"pocketed": [[3, 1]]}})
    now = before.copy()
    now[[3, 12]] = np.nan  # the robot's 3 and a 12 the person potted
    turn = m.observe(now)
    assert turn["robot_pocketed"] == [3] and turn["opponent_pocketed"] == [12]
    assert m.group == "solids" and m.turn == "robot"


def test_observe_missing_cue_ball_means_ball_in_hand():
    m = Match()
    m.set_group("solids")
    before = table(1, 2, 9)
    m.robot_shot(before, {"predicted": {"pocketed": []}})
    now = before.copy()
    now[0] = np.nan
    m.observe(now)
    assert m.robot_in_hand


def test_observe_eight_gone():
    m = Match()
    m.set_group("solids")
    before = table(8, 9)
    m.robot_shot(before, {"predicted": {"pocketed": [[8, 2]]}})
    now = before.copy()
    now[8] = np.nan
    m.observe(now)
    assert m.result == "won"
    m.new_game()
    m.set_group("solids")
    before = table(1, 8)  # the person had stripes cleared and potted the eight
    m.robot_shot(before, {"predicted": {"pocketed": []}})
    now = before.copy()
    now[8] = np.nan
    m.observe(now)
    assert m.result == "lost"


def test_user_controls_and_bad_input():
    m = Match()
    m.ball_in_hand_to("robot", kitchen=True)
    assert m.robot_in_hand and m.kitchen and m.turn == "robot"
    with pytest.raises(BadInput):
        m.set_group("plaids")
    with pytest.raises(BadInput):
        m.set_turn("referee")
    with pytest.raises(BadInput):
        m.end("draw")
    j = m.to_json()
    assert j["ball_in_hand"] == "robot" and j["turn"] == "robot" and j["score"]["robot"] == 0


def test_outcome_of_a_simulated_shot():
    import physics

    balls = layouts.rack(P)
    out = physics.simulate(balls, np.array([0.0]), np.array([4.5]), P)
    o = Outcome.of(out)
    assert o.pocket.shape == (16,) and isinstance(o.first_contact, int)


def test_robot_played_hands_the_turn_over_on_a_miss_keeps_it_on_a_pot():
    m = broken()
    m.turn = "robot"
    before = table(1, 2, 9, 10)
    m.robot_shot(before, {"predicted": {"pocketed": [[1, 2]]}})
    after = before.copy()
    after[1] = np.nan
    turn = m.robot_played(before, outcome(pocketed=[1], first=1), after, P)
    assert turn["success"] and m.turn == "robot" and m.group == "solids"
    assert m.robot_played(before, outcome(), after, P) is None  # judged once only
    m.robot_shot(after, {"predicted": {"pocketed": [[2, 0]]}})
    turn = m.robot_played(after, outcome(first=2), after, P)  # a miss, no foul
    assert not turn["success"] and not turn["foul"] and m.turn == "opponent"
    assert m.ball_in_hand is None
    # The person then pots one of the robot's solids and one of theirs: both theirs.
    now = after.copy()
    now[[2, 9]] = np.nan
    seen = m.observe(now)
    assert seen["robot_pocketed"] == [] and seen["opponent_pocketed"] == [2, 9]
    assert m.turn == "robot" and not m.over


def test_robot_played_foul_gives_the_person_ball_in_hand_then_clears_it():
    m = broken()
    m.set_group("solids")
    m.turn = "robot"
    before = table(1, 9)
    m.robot_shot(before, None)
    m.robot_played(before, outcome(first=9), before, P)  # the person's ball first: a foul
    assert m.turn == "opponent" and m.ball_in_hand == "opponent"
    m.observe(before)  # the person placed the cue ball and played: the robot's turn, no hand
    assert m.turn == "robot" and m.ball_in_hand is None


def test_robot_played_eight_ends_the_game_before_the_next_photo():
    m = broken()
    m.set_group("solids")
    m.turn = "robot"
    before = table(8, 9)
    m.robot_shot(before, {"predicted": {"pocketed": [[8, 2]]}})
    m.robot_played(before, outcome(pocketed=[8], first=8), before, P)
    assert m.result == "won" and m.score["robot"] == 1


def test_person_breaks_and_scratches_robot_places_behind_the_head_string():
    m = Match(breaker="opponent")
    assert m.turn == "opponent" and not m.broken
    now = table(*range(1, 16))
    now[0] = np.nan  # the cue ball went in on the person's break
    turn = m.observe(now)
    assert m.broken and m.robot_in_hand and m.kitchen and m.turn == "robot"
    assert "break" in turn["reason"]
    m2 = Match(breaker="opponent")
    m2.observe(table(*range(1, 16)))  # a clean break: the robot plays from where the ball lies
    assert m2.broken and m2.ball_in_hand is None and m2.turn == "robot"
