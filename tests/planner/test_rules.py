"""8-ball rules: each predicate and the judged outcome of hand-made simulator results."""

from types import SimpleNamespace

import numpy as np
import pytest

from physics import rules
from physics.errors import BadInput
from physics.params import Params
from physics.rules import eight_ball as eb

P = Params()


def present(*ids):
    mask = np.zeros(16, bool)
    mask[[0, *ids]] = True
    return mask


def outcome(first, pocketed=(), cushion=True):
    pocket = np.full((1, 16), -1)
    for b, k in pocketed:
        pocket[0, b] = k
    return SimpleNamespace(
        first_contact=np.array([first]), pocket=pocket, cushion_after_contact=np.array([cushion])
    )


def test_registry_knows_eight_ball_and_refuses_others():
    assert rules.get("eight_ball") is eb
    with pytest.raises(BadInput):
        rules.get("snooker")


def test_targets_follow_the_group_and_the_eight():
    table = present(1, 2, 8, 9)
    assert eb.targets(table, "solids") == {1, 2}
    assert eb.targets(table, "stripes") == {9}
    assert eb.targets(table, "open") == {1, 2, 9}
    assert eb.targets(present(8, 9), "solids") == {8}
    assert eb.on_final(present(8, 9), "solids") and not eb.on_final(table, "solids")


def test_legal_pot_of_own_ball_succeeds_and_scores_a_pot():
    v = eb.judge(outcome(1, [(1, 3)]), present(1, 8, 9), "solids", P)
    assert v.success[0] and not v.foul[0]
    assert v.score[0] == pytest.approx(P.planner.weight_pot)


@pytest.mark.parametrize(
    "shot, reason",
    [
        (outcome(9), eb.WRONG_BALL),
        (outcome(8), eb.WRONG_BALL),
        (outcome(-1), eb.NO_CONTACT),
        (outcome(1, cushion=False), eb.NO_RAIL),
        (outcome(1, [(0, 2), (1, 3)]), eb.SCRATCH),
    ],
)
def test_fouls_are_named_and_never_succeed(shot, reason):
    v = eb.judge(shot, present(1, 8, 9), "solids", P)
    assert v.reason[0] == reason and v.foul[0] and not v.success[0]
    assert v.score[0] <= P.planner.weight_foul


def test_a_pot_counts_as_reaching_a_pocket_after_contact():
    v = eb.judge(outcome(1, [(1, 0)], cushion=False), present(1, 9), "solids", P)
    assert v.success[0]


def test_the_eight_early_loses_and_on_the_eight_wins():
    early = eb.judge(outcome(1, [(8, 0)]), present(1, 8), "solids", P)
    assert early.loss[0] and not early.success[0] and early.reason[0] == eb.EIGHT_EARLY
    win = eb.judge(outcome(8, [(8, 0)]), present(8, 9), "solids", P)
    assert win.win[0] and win.success[0]
    assert win.score[0] == pytest.approx(P.planner.weight_win)
    scratch = eb.judge(outcome(8, [(8, 0), (0, 1)]), present(8, 9), "solids", P)
    assert scratch.loss[0] and not scratch.win[0]


def test_opponent_ball_potted_is_no_foul_but_costs():
    v = eb.judge(outcome(1, [(1, 0), (9, 5)]), present(1, 9), "solids", P)
    assert v.success[0]
    assert v.score[0] == pytest.approx(P.planner.weight_pot + P.planner.weight_opponent_pot)


def test_open_table_counts_any_object_ball_but_not_the_eight_first():
    assert eb.judge(outcome(9, [(9, 1)]), present(1, 8, 9), "open", P).success[0]
    assert eb.judge(outcome(8), present(1, 8, 9), "open", P).foul[0]


def test_group_after_assigns_on_one_group_only():
    assert eb.group_after("open", [3], foul=False) == "solids"
    assert eb.group_after("open", [3, 12], foul=False) == "open"
    assert eb.group_after("open", [12], foul=True) == "open"
    assert eb.group_after("stripes", [3], foul=False) == "stripes"


def test_next_targets_turn_to_the_eight_when_the_group_is_cleared():
    final = np.full((2, 16, 2), np.nan)
    final[:, [0, 8, 9]] = 0.5
    final[1, 2] = 0.5
    pocket = np.full((2, 16), -1)
    pocket[:, 1] = 0
    mask = eb.next_targets(final, pocket, np.array([False, False]), "solids")
    assert np.flatnonzero(mask[0]).tolist() == [8]
    assert np.flatnonzero(mask[1]).tolist() == [2]
    open_mask = eb.next_targets(final, pocket, np.array([False, False]), "open")
    assert np.flatnonzero(open_mask[1]).tolist() == [2]  # potting the 1 made the shooter solids


def test_opponent_targets_are_the_other_group_then_the_eight():
    final = np.full((3, 16, 2), np.nan)
    final[:, [0, 1, 8, 9]] = 0.5
    final[1, 9] = np.nan  # the stripes are cleared
    final[2, 1] = np.nan
    solids_shooter = eb.opponent_targets(final, "solids")
    assert set(np.flatnonzero(solids_shooter[0])) == {9}
    assert set(np.flatnonzero(solids_shooter[1])) == {8}
    assert set(np.flatnonzero(eb.opponent_targets(final[:1], "open")[0])) == {1, 9}
    assert set(np.flatnonzero(eb.opponent_targets(final[2:], "stripes")[0])) == {8}
