"""The planner's stages one by one: candidates → sweep → robust → confirm → choice (position
play inside robust and confirm), on the real simulator with small counts."""

import math

import numpy as np
import pytest

from physics import planner, position, robot, rules
from physics.params import Params

FAST = Params().with_values(
    {"planner": {"angle_step_deg": 8.0, "robust_top": 8, "robust_samples": 32}}
)
R = FAST.ball.radius


def straight_in():
    """Ball 1 before pocket 3 at a 25° cut, a stripe and the eight elsewhere (as in
    test_planner)."""
    aim = position.pocket_aims(FAST)[0][3]
    d = np.array([1.0, 1.0]) / math.sqrt(2)
    cut = math.radians(25)
    back = np.array([[math.cos(cut), -math.sin(cut)], [math.sin(cut), math.cos(cut)]]) @ d
    obj = aim - 0.3 * d
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1], balls[9], balls[8] = obj - 0.3 * back, obj, (0.3, 0.2), (0.4, 0.7)
    return balls


@pytest.fixture(scope="module")
def staged():
    table = planner._table(straight_in(), "solids", FAST, None)
    cands = planner.candidates(table, FAST)
    sw = planner.sweep(table, cands, FAST)
    rb = planner.robust(table, sw, FAST)
    cf = planner.confirm(table, sw, rb, FAST)
    return table, cands, sw, rb, cf


def test_the_situation_names_the_rules_and_the_legal_balls():
    table = planner._table(straight_in(), "solids", FAST, None)
    assert table.rules is rules.get("eight_ball") and table.legal == {1}
    assert table.present.sum() == 4


def test_candidates_cover_the_grid_and_the_ghost_balls_at_every_power(staged):
    table, c, *_ = staged
    assert c.n_grid == round(360 / FAST.planner.angle_step_deg)
    assert math.isclose(c.step, math.radians(FAST.planner.angle_step_deg))
    per_power = [(c.powers == p).sum() for p in (1, 2, 3)]
    assert per_power[0] == per_power[1] == per_power[2] == len(c.angles) // 3
    assert (~c.on_grid).any()  # the exact ghost-ball directions
    assert robot.feasible(table.balls, c.angles, FAST).all()
    grid = c.angles[c.on_grid]
    assert np.allclose(grid, c.grid_index[c.on_grid] * c.step)
    assert c.infeasible + len(c.angles) >= 3 * c.n_grid


def test_the_sweep_judges_every_candidate_and_charts_the_grid_by_power(staged):
    _, c, sw, *_ = staged
    assert sw.verdict.score.shape == c.angles.shape
    assert sw.by_angle.shape == (3, c.n_grid)
    g = c.on_grid
    assert np.array_equal(sw.by_angle[c.powers[g] - 1, c.grid_index[g]], sw.verdict.score[g])
    assert np.isnan(sw.by_angle).sum() == 3 * c.n_grid - g.sum()  # infeasible grid shots
    chart = sw.to_json()
    assert chart["angle_step_deg"] == pytest.approx(FAST.planner.angle_step_deg)
    assert [len(row) for row in chart["scores"]] == [c.n_grid] * 3
    assert sum(v is None for row in chart["scores"] for v in row) == 3 * c.n_grid - g.sum()


def test_robust_re_simulates_distinct_legal_candidates_and_ranks_them(staged):
    _, c, sw, rb, _ = staged
    cfg = FAST.planner
    assert len(set(rb.chosen.tolist())) == len(rb.chosen) <= cfg.robust_top + cfg.robust_safeties
    assert not sw.verdict.foul[rb.chosen].any()
    assert sorted(rb.order.tolist()) == list(range(len(rb.chosen)))
    ev = rb.estimate
    for name in ("expected", "p_success", "p_position", "p_handed", "p_foul"):
        assert getattr(ev, name).shape == rb.chosen.shape
    assert ((0 <= ev.p_success) & (ev.p_success <= 1)).all()
    assert set(rb.intents) <= {"pot", "safety"} and rb.n_tables == planner.ROBUST_TABLES
    best = rb.order[0]
    assert ev.expected[best] == ev.expected[rb.order].max() or rb.intents[best] != "pot"


def test_estimates_are_seeded(staged):
    table, c, _, rb, _ = staged
    i = rb.chosen[:3]

    def once():
        return planner.estimate(table, c.angles[i], c.powers[i], 8, 2, FAST,
                                np.random.default_rng(11))  # fmt: skip

    a, b = once(), once()
    assert np.array_equal(a.expected, b.expected) and np.array_equal(a.p_success, b.p_success)


def test_confirm_measures_the_finalists_again_and_ranks_them_first(staged):
    _, _, _, rb, cf = staged
    cfg = FAST.planner
    assert 0 < cf.confirmed <= cfg.confirm_top + 1
    assert np.array_equal(cf.chosen, rb.chosen)
    finalists = set(cf.order[: cf.confirmed].tolist())
    assert finalists >= set(rb.order[: cfg.confirm_top].tolist())
    others = [j for j in range(len(rb.chosen)) if j not in finalists]
    assert np.array_equal(cf.estimate.expected[others], rb.estimate.expected[others])
    assert any(cf.estimate.expected[j] != rb.estimate.expected[j] for j in finalists)


def test_no_confirmation_samples_leave_the_robust_ranking(staged):
    table, _, sw, rb, _ = staged
    off = FAST.with_values({"planner": {"confirm_samples": 0}})
    assert planner.confirm(table, sw, rb, off) is rb


def test_choice_takes_the_best_ranked_and_the_plan_carries_its_sweep(staged):
    table, c, sw, _, cf = staged
    ch = planner.choice(table, sw, cf, FAST)
    i = cf.chosen[cf.order[0]]
    assert ch.shot.angle == pytest.approx(c.angles[i]) and ch.shot.power == c.powers[i]
    assert ch.score == cf.estimate.expected[cf.order[0]]
    assert len(ch.alternatives) == FAST.planner.alternatives
    assert ch.intent == "pot" and ch.predicted["pocketed"][0][0] == 1
    p = planner.plan(straight_in(), "solids", FAST, paths=False)
    assert p.shot == ch.shot and p.to_json()["sweep"] == sw.to_json()


def test_position_play_hands_the_opponent_ball_in_hand_after_a_foul(staged):
    table, c, sw, *_ = staged
    foul = np.flatnonzero(sw.verdict.foul)[:4]
    legal_miss = np.flatnonzero(~sw.verdict.foul & ~sw.verdict.success)[:4]
    pot = np.flatnonzero(sw.verdict.success)[:4]
    idx = np.concatenate([foul, legal_miss, pot])
    out = planner.Outcomes(*(np.asarray(getattr(sw.outcome, n))[idx]
                             for n in planner.Outcomes.__dataclass_fields__))  # fmt: skip
    v = table.rules.judge(out, table.present, table.group, FAST)
    pos = planner.position_play(table, out, v, FAST)
    nf, nm = len(foul), len(legal_miss)
    assert (pos.handed[:nf] == 1).all() and (pos.own[:nf + nm] == 0).all()
    assert ((0 <= pos.handed[nf:nf + nm]) & (pos.handed[nf:nf + nm] <= 1)).all()
    assert (pos.handed[nf + nm:] == 0).all()
    alone = FAST.with_values({"planner": {"practice": True}})
    practice = planner.position_play(table, out, v, alone)
    assert (practice.handed[nf:] == 0).all()  # in practice a legal miss keeps the table
