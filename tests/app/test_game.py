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
