"""The planner end to end on the real simulator, with small candidate counts (fast)."""

import json
import math

import numpy as np
import pytest

from physics import position, robot
from physics.errors import BadInput
from physics.game import GameRecord
from physics.params import Params
from physics.planner import plan

# A coarse sweep and few noise samples keep each plan under a few seconds on the CPU; every
# stage uses one chunk size of the simulator so the suite compiles it once.
FAST = Params().with_values(
    {"planner": {"angle_step_deg": 8.0, "robust_top": 8, "robust_samples": 32}}
)
R = FAST.ball.radius
EXACT = 1e-9  # m: the striker placement is plain geometry
EASY_POT = 0.8  # least success probability of a short straight pot


def table(**balls):
    out = np.full((16, 2), np.nan)
    for name, xy in balls.items():
        out[int(name[1:])] = xy
    return out


def straight_in():
    """Ball 1 on the diagonal to pocket 3, the cue ball behind it for a 25° cut (a dead
    straight shot would follow the object ball into the pocket)."""
    aim = position.pocket_aims(FAST)[0][3]
    d = np.array([1.0, 1.0]) / math.sqrt(2)
    cut = math.radians(25)
    back = np.array([[math.cos(cut), -math.sin(cut)], [math.sin(cut), math.cos(cut)]]) @ d
    obj = aim - 0.3 * d
    return table(b0=obj - 0.3 * back, b1=obj, b9=(0.3, 0.2), b8=(0.4, 0.7))


def test_plans_the_straight_pot_with_high_success():
    p = plan(straight_in(), "solids", FAST, paths=False)
    assert p.shot is not None
    assert p.predicted["first_contact"] == 1
    assert [1, 3] in p.predicted["pocketed"] and not p.predicted["scratch"]
    assert p.success_probability >= EASY_POT
    cue = straight_in()[0]
    back = R + FAST.machine.standoff
    assert p.shot.x == pytest.approx(cue[0] - back * math.cos(p.shot.angle), abs=EXACT)
    assert p.shot.y == pytest.approx(cue[1] - back * math.sin(p.shot.angle), abs=EXACT)
    assert p.shot.power in (1, 2, 3) and 0 <= p.shot.angle < 2 * math.pi


def test_plan_json_is_the_api_plan_object_with_paths():
    p = plan(straight_in(), "solids", FAST)
    j = json.loads(json.dumps(p.to_json()))
    for key in ("shot", "score", "success_probability", "predicted", "paths", "alternatives",
                "balls", "timings"):  # fmt: skip
        assert key in j
    assert set(j["shot"]) == {"x", "y", "angle", "power"}
    assert {"0", "1"} <= set(j["paths"]["balls"]) and j["paths"]["dt"] > 0
    assert len(j["balls"]) == 16 and j["balls"][2] is None
    assert all(set(a) >= {"shot", "score", "success_probability", "predicted"}
               for a in j["alternatives"])  # fmt: skip
    assert {"sweep", "robust", "position", "total"} <= set(j["timings"])


def test_open_table_never_plays_the_eight_first():
    balls = table(b0=(0.6, 0.46), b8=(1.2, 0.46), b3=(1.3, 0.75), b12=(0.9, 0.15))
    p = plan(balls, "open", FAST, paths=False)
    assert p.shot is not None and p.predicted["first_contact"] in (3, 12)


def test_on_the_eight_plays_the_eight():
    balls = table(b0=(0.6, 0.46), b8=(1.2, 0.46), b12=(0.9, 0.15))
    p = plan(balls, "solids", FAST, paths=False)
    assert p.on_eight and p.predicted["first_contact"] == 8


def test_game_record_supplies_the_group():
    balls = straight_in()
    game = GameRecord(group="stripes")
    game.observe(balls)
    p = plan(balls, params=FAST, game=game, paths=False)
    assert p.group == "stripes" and p.predicted["first_contact"] == 9


def test_proposed_shots_are_all_mechanically_possible():
    balls = table(b0=(0.9, R + 0.001), b1=(0.9, 0.35), b2=(1.2, 0.2), b9=(0.6, 0.6))
    p = plan(balls, "solids", FAST, paths=False)
    angles = [p.shot.angle] + [a["shot"]["angle"] for a in p.alternatives]
    assert robot.feasible(balls, np.array(angles), FAST).all()


def test_no_room_for_the_striker_means_no_shot():
    cue = np.array([0.9, 0.46])
    ring = {f"b{b}": cue + (2 * R + 0.001) * np.array([math.cos(a), math.sin(a)])
            for b, a in zip(range(1, 7), np.arange(6) * math.pi / 3, strict=True)}  # fmt: skip
    p = plan(table(b0=cue, **ring), "solids", FAST)
    assert p.shot is None and "striker" in p.message and p.hint
    assert p.to_json()["shot"] is None


def test_nothing_to_play_means_no_shot():
    p = plan(table(b0=(0.9, 0.46)), "open", FAST)
    assert p.shot is None and p.message


def test_plans_are_repeatable():
    a = plan(straight_in(), "solids", FAST, paths=False)
    b = plan(straight_in(), "solids", FAST, paths=False)
    assert a.shot == b.shot and a.success_probability == b.success_probability


def test_bad_input_is_refused_with_a_hint():
    with pytest.raises(BadInput):
        plan(straight_in(), "spots", FAST)
    overlapping = straight_in()
    overlapping[2] = overlapping[1] + 0.01
    with pytest.raises(BadInput) as e:
        plan(overlapping, "solids", FAST)
    assert e.value.hint


def test_robust_stage_samples_several_table_states():
    p = plan(straight_in(), "solids", FAST, paths=False)
    assert p.counts["robust_tables"] > 1
    exact = FAST.with_values({"noise": {"position": 0.0}})
    assert plan(straight_in(), "solids", exact, paths=False).counts["robust_tables"] == 1


HARD_POT = table(b0=(0.446, 0.131), b7=(1.308, 0.299), b8=(1.65, 0.331), b13=(1.055, 0.078),
                 b14=(0.552, 0.848))  # fmt: skip
LONG_ODDS = 0.5  # a pot below this chance is worth less than a safety that leaves nothing
SAFE_LEAVE = 0.15  # the opponent's next-pot chance a good safety leaves, at most


def test_a_long_odds_pot_gives_way_to_a_safety_when_the_opponents_table_counts():
    # HARD_POT's safety and its odds were laid out in the seed's physics (realistic throw and
    # cushions move the safety's leave): this test is about the planner's weighing, not physics.
    weighed = FAST.with_values({
        "physics": {"model": "seed"},
        "planner": {"min_pot_chance": 0.0, "weight_opponent_table": 6.0},
    })  # fmt: skip
    p = plan(HARD_POT, "solids", weighed, paths=False)
    assert p.intent == "safety" and p.message.startswith("safety")
    assert p.opponent_value <= SAFE_LEAVE and p.predicted["first_contact"] == 7
    careless = weighed.with_values({"planner": {"weight_opponent_table": 0.0}})
    q = plan(HARD_POT, "solids", careless, paths=False)
    assert q.intent == "pot" and q.success_probability < LONG_ODDS


def test_no_pot_below_the_least_chance_while_a_safety_can_be_played():
    careless = FAST.with_values({"planner": {"weight_opponent_table": 0.0}})
    assert plan(HARD_POT, "solids", careless, paths=False).intent == "safety"
    bold = careless.with_values({"planner": {"min_pot_chance": 0.0}})
    assert plan(HARD_POT, "solids", bold, paths=False).intent == "pot"


def test_an_easy_pot_is_attempted():
    p = plan(straight_in(), "solids", FAST, paths=False)
    assert p.intent == "pot" and p.opponent_value <= 1 - EASY_POT


POSITION_LEAVE = 0.25  # the next-pot chance a practice position shot leaves itself, at least


def test_in_practice_a_long_odds_pot_gives_way_to_a_position_shot():
    alone = FAST.with_values({"planner": {"practice": True}})
    p = plan(HARD_POT, "solids", alone, paths=False)
    assert p.intent == "safety" and p.message.startswith("position shot")
    assert p.position_value >= POSITION_LEAVE


def test_model_error_alone_spreads_the_samples_over_tables():
    exact = FAST.with_values({"noise": {"position": 0.0, "model_rel": 0.1}})
    assert plan(straight_in(), "solids", exact, paths=False).counts["robust_tables"] > 1


def _two_shots(pot_chance: float, leave: float):
    """The estimates of a pot attempt (``pot_chance``) and a safety leaving ``leave``."""
    from physics.planner import Estimate

    ev = Estimate(expected=np.array([pot_chance * 2 - (1 - pot_chance), -2 * leave]),
                  p_success=np.array([pot_chance, 0.0]), p_position=np.zeros(2),
                  p_handed=np.array([(1 - pot_chance) * 0.5, leave]), p_foul=np.zeros(2),
                  position_seconds=0.0)  # fmt: skip
    return ev, ("pot", "safety")


LIKELY_POT = 0.7  # below min_pot_chance (0.75), yet likely
POOR_SAFETY = 0.6  # the opponent's next-pot chance a poor safety leaves
GOOD_SAFETY = 0.1


def test_a_likely_pot_gives_way_only_to_a_safety_that_leaves_little():
    from physics.planner import _rank

    cfg = FAST.planner
    assert cfg.min_pot_chance > LIKELY_POT
    any_safety = FAST.with_values({"planner": {"safety_max_leave": 1.0}}).planner
    strict = FAST.with_values({"planner": {"safety_max_leave": 0.3,
                                           "least_pot_chance": 0.0}}).planner  # fmt: skip
    ev, intents = _two_shots(LIKELY_POT, POOR_SAFETY)
    assert _rank(ev, intents, any_safety)[0] == 1  # the poor safety, by the hard threshold
    assert _rank(ev, intents, strict)[0] == 0  # the pot: the safety leaves too much
    ev, intents = _two_shots(LIKELY_POT, GOOD_SAFETY)
    assert _rank(ev, intents, strict)[0] == 1  # a real safety still wins


LONG_ODDS_POT = 0.4


def test_long_odds_still_give_way_to_a_poor_safety_below_the_least_chance():
    from physics.planner import _rank

    strict = FAST.with_values({"planner": {"safety_max_leave": 0.3,
                                           "least_pot_chance": 0.0}}).planner  # fmt: skip
    floored = FAST.with_values({"planner": {"safety_max_leave": 0.3,
                                            "least_pot_chance": 0.5}}).planner  # fmt: skip
    ev, intents = _two_shots(LONG_ODDS_POT, POOR_SAFETY)
    assert _rank(ev, intents, strict)[0] == 0  # by expected score, the long-odds pot
    assert _rank(ev, intents, floored)[0] == 1  # below the least chance: the safety
    ev, intents = _two_shots(LIKELY_POT, POOR_SAFETY)
    assert _rank(ev, intents, floored)[0] == 0  # above it: the pot
