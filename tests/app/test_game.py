"""The game against a person on the server: the /api/game routes (controls, turns, bad input,
the history on disk) and the robot's turns of the game keeper (ball in hand: the placement,
its confirmation by the photo, the plan remade when the ball lies elsewhere)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from physics.errors import BadInput
from tests.app.test_api import assert_error
from tests.app.test_pipeline import final_timeline, sparse_table

PLACE_OFF = 0.1  # m: a cue ball placed this far from the spot is not where the plan wanted it


def test_game_controls_turns_and_history(client_factory):
    client, services = client_factory(camera="phone")
    g = client.get("/api/game").json()
    assert g["turn"] == "robot" and g["group"] == "open" and g["result"] is None
    g = client.post("/api/game/new", json={"breaker": "opponent"}).json()
    assert g["turn"] == "opponent" and g["breaker"] == "opponent"
    body = assert_error(client.post("/api/game/take-shot", json={}), 409, "not_robot_turn")
    assert "opponent" in body["detail"]
    assert_error(client.post("/api/game/group", json={"group": "plaids"}), 400)
    assert_error(client.post("/api/game/turn", json={"player": "referee"}), 422)
    g = client.post("/api/game/group", json={"group": "stripes"}).json()
    assert g["group"] == "stripes" and g["opponent_group"] == "solids"
    g = client.post("/api/game/ball-in-hand", json={"player": "robot"}).json()
    assert g["ball_in_hand"] == "robot" and g["turn"] == "robot"
    g = client.post("/api/game/end", json={"result": "won"}).json()
    assert g["result"] == "won" and g["score"] == {"robot": 1, "opponent": 0}
    assert_error(client.post("/api/game/take-shot", json={"confirm": True}), 409, "game_over")
    status = client.get("/api/status").json()
    assert status["match"]["result"] == "won"
    saved = json.loads((services.store.root / g["history_file"]).read_text())
    assert saved["game"]["score"]["robot"] == 1
    assert [e["event"] for e in saved["events"]][-1] == "end"
    g = client.post("/api/game/new", json={"breaker": "robot"}).json()
    assert g["game"] == 2 and g["score"]["robot"] == 1 and g["result"] is None
    assert client.get("/api/game/history").json()["turns"] == []


@pytest.fixture
def keeper(tmp_path, test_params):
    from app.server.events import EventHub
    from app.server.game import GameKeeper
    from app.server.stages import PlannerStage
    from app.server.storage import RunStore

    store = RunStore(tmp_path)
    hub = EventHub()
    yield GameKeeper(store, hub, test_params), PlannerStage(test_params)
    hub.close()
    store.close()


def table() -> np.ndarray:
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1], balls[9], balls[8] = (0.5, 0.46), (1.2, 0.5), (1.4, 0.25), (1.0, 0.72)
    return balls


def test_ball_in_hand_placement_confirmed_or_replanned(keeper):
    k, planner = keeper
    k.control("group", group="solids")
    k.control("ball_in_hand", player="robot")
    first = k.plan_turn(table(), "0001-mcu", planner)
    assert first["awaiting_place"] and first["place"] is not None
    assert k.to_json()["place"] == first["place"]
    placed = table()
    placed[0] = np.array(first["place"]) + [0.005, 0.0]  # within the tolerance
    sent = k.plan_turn(placed, "0002-mcu", planner)
    assert not sent.get("awaiting_place") and sent["placement_check"]["confirmed"]
    assert sent["shot"]["angle"] == pytest.approx(first["shot"]["angle"])
    assert k.match.ball_in_hand is None and k.to_json()["place"] is None
    # Again, but the person puts the ball elsewhere: the plan is remade from there.
    k.control("ball_in_hand", player="robot")
    again = k.plan_turn(table(), "0003-mcu", planner)
    elsewhere = table()
    elsewhere[0] = np.array(again["place"]) + [PLACE_OFF, 0.0]
    if np.linalg.norm(elsewhere[0] - elsewhere[1]) < 0.06:
        elsewhere[0] = np.array(again["place"]) - [PLACE_OFF, 0.0]
    remade = k.plan_turn(elsewhere, "0004-mcu", planner)
    assert remade["placement_check"]["confirmed"] is False
    assert remade["balls"][0] == pytest.approx(list(elsewhere[0]), abs=1e-4)
    turns = k.history_json()["turns"]
    assert len(turns) == 4 and turns[1]["placement"]["confirmed"]


def test_observed_eight_ends_the_game(keeper):
    k, planner = keeper
    k.control("group", group="solids")
    balls = table()
    balls[1] = np.nan  # solids cleared: the robot is on the eight
    k.plan_turn(balls, "0001-mcu", planner)
    k.match.expected = {"predicted": {"pocketed": [[8, 3]]}}
    after = balls.copy()
    after[8] = np.nan
    with pytest.raises(BadInput) as err:
        k.plan_turn(after, "0002-mcu", planner)
    assert err.value.code == "game_over"
    assert k.match.result == "won" and k.to_json()["score"]["robot"] == 1


def test_take_shot_with_ball_in_hand_shows_the_spot(recorder, client_factory):
    client, services = client_factory()
    services.hub.listen(recorder.hub_listener)
    sparse_table(services.robot)
    client.post("/api/game/group", json={"group": "solids"})
    client.post("/api/game/ball-in-hand", json={"player": "robot"})
    r = client.post("/api/game/take-shot", json={})
    assert r.status_code == 200, r.text
    tl = final_timeline(recorder)
    assert tl["outcome"] == "place", tl
    plan = recorder.wait_for("plan", 5)["plan"]
    assert plan["awaiting_place"] and len(plan["place"]) == 2
    assert client.get("/api/game").json()["place"] == plan["place"]


GAME_TURNS = 60  # robot turns before the scripted game is abandoned (a failure)


def test_scripted_person_plays_a_whole_game_against_the_keeper(keeper, test_params):
    """A whole game: the robot's turns through the keeper (photos = the true table), the
    person's shots (the straight-in baseline) simulated between them, one foul of the person
    ("I fouled": ball in hand), until the keeper sees the eight go down. A referee match with
    full knowledge of every shot runs beside it; the keeper's groups and result must agree."""
    import physics
    from physics import layouts, noise, selfplay
    from physics.match import Match, Outcome

    k, planner = keeper
    params = test_params
    rng = np.random.default_rng(5)
    referee = Match(breaker="robot")
    balls = layouts.rack(params, rng)
    brk = physics.simulate(balls, np.array([0.0]), np.array([params.power_speed(3)]), params)
    referee.shot("robot", balls, Outcome.of(brk), params)
    balls = layouts.respot_cue(layouts.respot(brk.final[0].copy(), 8, layouts.foot_spot(params),
                                              params), params)  # fmt: skip
    k.match.broken = True
    k.match.turn = referee.turn
    fouled = False
    item = 0

    def play(angle, power, shooter):
        nonlocal balls
        a, v = noise.executed(angle, params.power_speed(power), params.noise, rng)
        out = physics.simulate(balls, np.atleast_1d(a), np.atleast_1d(v), params)
        referee.shot(shooter, balls, Outcome.of(out), params)
        balls = out.final[0].copy()
        if shooter == "robot" and np.isnan(balls[0, 0]):  # the person takes ball in hand
            balls = layouts.respot_cue(balls, params)
        elif np.isnan(balls[0, 0]):  # the person scratched: they say so, the robot has it in hand
            k.control("ball_in_hand", player="robot")
            balls = layouts.respot_cue(balls, params)

    for _ in range(GAME_TURNS):
        if referee.over:
            break
        if referee.turn == "opponent":
            if not fouled and referee.group != "open":  # one foul: the person scratches
                fouled = True
                balls[0] = np.nan
                referee.ball_in_hand_to("robot")
                k.control("ball_in_hand", player="robot")
                balls = layouts.respot_cue(balls, params)  # the cue ball comes back to hand
                continue
            shot = selfplay.baseline_shot(balls, referee.group_of("opponent"), params)
            if shot is None:
                referee.ball_in_hand_to("robot")
                k.control("ball_in_hand", player="robot")
                continue
            play(shot[0], shot[1], "opponent")
            continue
        item += 1
        try:
            plan = k.plan_turn(balls, f"{item:04d}-mcu", planner)
        except BadInput as exc:
            assert exc.code == "game_over"
            break
        if plan.get("awaiting_place"):
            balls[0] = np.nan
            balls[0] = plan["place"]
            item += 1
            plan = k.plan_turn(balls, f"{item:04d}-mcu", planner)
            assert plan["placement_check"]["confirmed"]
        if plan["shot"] is None:
            referee.ball_in_hand_to("opponent")
            continue
        play(plan["shot"]["angle"], plan["shot"]["power"], "robot")
    assert referee.over, "the game did not end"
    if not k.match.over:  # the robot's last shot ended it: the next photo shows it
        with pytest.raises(BadInput):
            k.plan_turn(balls, "9999-mcu", planner)
    assert fouled
    assert k.match.result == referee.result, (k.match.reason, referee.reason)
    assert k.match.group == referee.group
    history = k.history_json()
    assert any(t.get("placement", {}).get("confirmed") for t in history["turns"])
    assert k.match.score[{"won": "robot", "lost": "opponent"}[referee.result]] == 1


def test_robot_shot_judged_as_played_and_a_cue_less_table_is_ball_in_hand(keeper, test_params):
    import physics

    k, planner = keeper
    k.control("group", group="solids")
    balls = table()
    k.plan_turn(balls, "0001-mcu", planner)
    # The robot's stroke as played: away from every ball, into the head cushion (a foul).
    out = physics.simulate(balls, np.array([np.pi]), np.array([0.3]), test_params)
    k.played("shot", balls, out, np.asarray(out.final[0]))
    assert k.match.turn == "opponent" and k.match.ball_in_hand == "opponent"
    assert k.history_json()["turns"][-1]["outcome"]["turn_to"] == "opponent"
    k.played("shot", balls, out, np.asarray(out.final[0]))  # told twice: judged once
    assert k.match.score == {"robot": 0, "opponent": 0} and k.match.turn == "opponent"
    # The person scratched: the robot's photo has no cue ball, which is ball in hand.
    k.control("turn", player="robot")
    cue_less = table()
    cue_less[0] = np.nan
    first = k.plan_turn(cue_less, "0002-mcu", planner)
    assert first["awaiting_place"] and k.match.robot_in_hand
    again = k.plan_turn(cue_less, "0003-mcu", planner)  # not placed yet: still awaited
    assert again["awaiting_place"] and k.to_json()["place"] == first["place"]


class RecordingPlanner:
    """A planner stage that remembers the mode each plan was asked in (and finds no shot)."""

    def __init__(self):
        self.asked = []

    def plan(self, balls, group="open", game=None, practice=None):
        self.asked.append((group, game, practice))
        return {"shot": None, "place": None, "group": group}


def test_the_robot_plans_in_game_mode_once_a_game_against_a_person_runs(keeper):
    k, _ = keeper
    planner = RecordingPlanner()
    k.plan_turn(table(), "0001-mcu", planner)
    assert planner.asked[-1][2] is None  # alone: the planner's own mode (practice, virtual)
    assert k.to_json()["mode"] == "practice"
    k.control("new", breaker="robot")
    k.control("group", group="stripes")
    k.plan_turn(table(), "0002-mcu", planner)
    group, game, practice = planner.asked[-1]
    assert practice is False and group == "stripes" and game is k.match
    assert k.to_json()["mode"] == "game"


def test_planner_stage_plans_in_the_mode_asked(test_params, monkeypatch):
    import physics
    from app.server.stages import PlannerStage

    seen = []

    class Result:
        def to_json(self):
            return {"shot": None, "alternatives": [], "paths": None}

    def fake_plan(balls, group, params, game):
        seen.append(params.planner.practice)
        return Result()

    monkeypatch.setattr(physics, "plan", fake_plan)
    stage = PlannerStage(test_params.with_values({"planner": {"practice": True}}))
    stage.plan(table(), "solids")
    stage.plan(table(), "solids", practice=False)
    stage.plan(table(), "solids", practice=True)
    assert seen == [True, False, True]
