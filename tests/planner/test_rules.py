"""8-ball rules: each predicate and the judged outcome of hand-made simulator results."""

from types import ModuleType, SimpleNamespace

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


# --- the contract every rules module keeps (physics.rules.Rules) ----------------------------


def contract_violations(m) -> list[str]:
    """What of the :class:`physics.rules.Rules` contract the module ``m`` breaks: its names, and
    its behaviour on three hand-made shots from a full table (no contact, a scratch, a legal
    pot of a target ball)."""
    if not isinstance(m, rules.Rules):
        return [f"lacks {n}" for n in rules.MEMBERS if not hasattr(m, n)]
    bad = []
    full = np.ones(16, bool)
    unassigned = m.GROUPS[0]
    legal = m.targets(full, unassigned)
    if not (isinstance(legal, frozenset) and legal and legal <= set(range(1, 16))):
        return [f"targets on a full table: {legal!r}"]
    ball = min(legal)
    pocket = np.full((3, 16), -1)
    pocket[1, m.CUE] = 0
    pocket[2, ball] = 3
    shots = SimpleNamespace(first_contact=np.array([-1, ball, ball]), pocket=pocket,
                            cushion_after_contact=np.array([False, True, True]))  # fmt: skip
    v = m.judge(shots, full, unassigned, P)
    for name in ("reason", "foul", "scratch", "own_pots", "win", "loss", "success", "score"):
        if np.shape(getattr(v, name)) != (3,):
            bad.append(f"Verdict.{name} is not one value per shot")
    if bad:
        return bad
    if not (v.foul[0] and v.foul[1] and v.scratch[1] and not v.foul[2] and v.success[2]):
        bad.append("judge: no contact and a scratch must foul, a legal pot succeed")
    if (v.success & v.foul).any() or not np.isfinite(v.score).all():
        bad.append("judge: a foul succeeded or a score is not finite")
    if not all(0 <= r < len(m.REASONS) for r in v.reason):
        bad.append("judge: a reason outside REASONS")
    final = np.zeros((3, 16, 2))
    final[pocket >= 0] = np.nan
    nxt = m.next_targets(final, pocket, v.foul, unassigned)
    if np.shape(nxt) != (3, 16) or nxt[:, m.CUE].any() or nxt[2, ball]:
        bad.append("next_targets: (N, 16), never the cue ball or a pocketed ball")
    if np.shape(m.opponent_targets(final, unassigned)) != (3, 16):
        bad.append("opponent_targets: (N, 16)")
    if m.group_after(unassigned, [ball], False) not in m.GROUPS:
        bad.append("group_after: not one of GROUPS")
    if m.other_group(unassigned) not in m.GROUPS:
        bad.append("other_group: not one of GROUPS")
    if m.winner([ball] if ball != m.FINAL_BALL else [], False, full, unassigned, False) is not None:
        bad.append("winner: the game ended without its final ball")
    if m.winner([m.FINAL_BALL], True, full, unassigned, False) is not False:
        bad.append("winner: the final ball on a foul must lose")
    return bad


def test_eight_ball_keeps_the_rules_contract():
    assert isinstance(eb, rules.Rules)
    assert contract_violations(eb) == []
    assert rules.get() is eb and rules.DEFAULT == P.planner.game == "eight_ball"


def tiny_rotation():
    """A test-only game, the least a rules module is: the lowest-numbered ball first, any ball
    pocketed by a legal shot keeps the visit, the nine pocketed legally wins (rotation, 9-ball
    style, with no push-out and no groups)."""
    m = ModuleType("tiny_rotation")
    m.GROUPS, m.CUE, m.FINAL_BALL, m.REASONS = ("open",), 0, 9, ("legal", "foul")

    def lowest(present):
        on = [b for b in range(1, 16) if present[b]]
        return min(on) if on else -1

    m.targets = lambda present, group: frozenset([lowest(present)] if lowest(present) > 0 else [])
    m.on_final = lambda present, group: lowest(present) == m.FINAL_BALL

    def judge(outcome, present, group, params):
        first, pocket = np.asarray(outcome.first_contact), np.asarray(outcome.pocket)
        scratch = pocket[:, 0] >= 0
        foul = (first != lowest(present)) | scratch
        pots = (pocket[:, 1:] >= 0).sum(axis=1)
        nine = pocket[:, m.FINAL_BALL] >= 0
        win, loss = nine & ~foul, nine & foul
        w = params.planner
        score = (w.weight_pot * np.where(foul, 0, pots) + w.weight_foul * foul
                 + w.weight_win * win + w.weight_loss * loss)  # fmt: skip
        return SimpleNamespace(reason=foul.astype(int), foul=foul, scratch=scratch, own_pots=pots,
                               win=win, loss=loss, success=~foul & (pots > 0),
                               score=score.astype(float))  # fmt: skip

    def next_targets(final, pocket, foul, group):
        on = ~np.isnan(np.asarray(final)[..., 0])
        on[:, 0] = False
        first = np.where(on.any(axis=1), on.argmax(axis=1), -1)
        return (np.arange(16)[None] == first[:, None]) & on

    m.judge, m.next_targets = judge, next_targets
    m.opponent_targets = lambda final, group: next_targets(final, None, None, group)
    m.other_group = lambda group: group
    m.group_after = lambda group, pocketed, foul: group
    m.winner = lambda pocketed, foul, present, group, on_break: (
        None if m.FINAL_BALL not in pocketed else not foul and not on_break)
    return m


def test_a_new_game_is_one_module_and_its_registration(monkeypatch):
    from physics.game import GameRecord
    from physics.planner import plan

    m = tiny_rotation()
    assert contract_violations(m) == []
    monkeypatch.setattr(rules, "REGISTRY", dict(rules.REGISTRY))
    rules.register("tiny_rotation", m)
    params = P.with_values({"planner": {"game": "tiny_rotation", "angle_step_deg": 10.0,
                                        "robust_top": 4, "robust_samples": 8}})  # fmt: skip
    # Ball 3 sits near the cue ball and a pocket, ball 1 far away: the rotation game must
    # hit the 1 first.
    balls = np.full((16, 2), np.nan)
    balls[0], balls[3], balls[1], balls[9] = (1.2, 0.6), (1.6, 0.75), (0.3, 0.2), (0.5, 0.7)
    p = plan(balls, "open", params, paths=False)
    assert p.shot is not None and p.predicted["first_contact"] == 1
    game = GameRecord(rules="tiny_rotation")
    game.observe(balls)
    game.observe(np.where(np.arange(16)[:, None] == 9, np.nan, balls), foul=False)
    assert game.result == "won"


def test_a_module_that_breaks_the_contract_is_not_registered(monkeypatch):
    monkeypatch.setattr(rules, "REGISTRY", dict(rules.REGISTRY))
    m = tiny_rotation()
    del m.winner
    assert not isinstance(m, rules.Rules)
    with pytest.raises(TypeError, match="winner"):
        rules.register("broken", m)
    assert "broken" not in rules.REGISTRY


def test_an_unknown_game_in_the_params_is_refused_with_the_known_ones():
    with pytest.raises(BadInput) as e:
        P.with_values({"planner": {"game": "snooker"}})
    assert "eight_ball" in e.value.hint
