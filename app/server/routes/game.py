"""``/api/game``: the game against a person (``app.server.game.GameKeeper``).

- ``GET /api/game``: turn, groups, ball in hand (and its spot), called pocket, result, score
- ``GET /api/game/history``: every turn of this game: photo, table state, plan, outcome
- ``POST /api/game/new`` ``{"breaker": "robot"|"opponent"}``: a new game, the score kept
- ``POST /api/game/group`` ``{"group": "solids"|"stripes"|"open"}``: the robot's group
- ``POST /api/game/turn`` ``{"player": "robot"|"opponent"}``: whose turn it is
- ``POST /api/game/ball-in-hand`` ``{"player": "robot", "kitchen": false}``: "I fouled"
- ``POST /api/game/end`` ``{"result": "won"|"lost"}`` (the robot's): the game ends
- ``POST /api/game/take-shot`` ``{"confirm": false}``: press take shot; off the robot's turn
  only with ``confirm`` (else 409 ``not_robot_turn``); a machine still waiting for the shot of
  a plan that asked for the cue ball to be placed is cancelled first
"""

from __future__ import annotations

import time
from typing import Literal

from fastapi import APIRouter
from pydantic import BaseModel

from app.server.deps import Authorized, ServicesDep
from app.server.schemas import Game, GameHistory, responses
from physics.errors import BadInput

router = APIRouter(prefix="/api/game", tags=["game"])

WAITING = ("requesting", "awaiting_shot")  # the µC's states of a request the PC has in hand
FREE_WAIT = 5.0  # s for the machine to come back to idle after its wait is cancelled


def _free_machine(robot) -> None:
    """The machine still waits for the shot of a request that ended without one (a plan that
    asked for the cue ball to be placed: the µC is not told): cancel that wait first, so that
    the press is a new request. On a real board the person presses cancel, then take shot."""
    if robot.state not in WAITING:
        return
    robot.press("cancel")
    deadline = time.monotonic() + FREE_WAIT
    while robot.state not in ("idle", "error") and time.monotonic() < deadline:
        time.sleep(0.02)

Player = Literal["robot", "opponent"]


class NewGame(BaseModel):
    breaker: Player = "robot"


class SetGroup(BaseModel):
    group: str


class SetTurn(BaseModel):
    player: Player


class BallInHand(BaseModel):
    player: Player = "robot"
    kitchen: bool = False


class EndGame(BaseModel):
    result: Literal["won", "lost"]


class TakeShot(BaseModel):
    confirm: bool = False


@router.get("", response_model=None, responses=responses(Game, "the game", 422))
def game(services: ServicesDep) -> dict:
    """The game's state (``physics.match.Match.to_json`` plus ``place``, ``called_pocket``)."""
    return services.game.to_json()


@router.get("/history", response_model=None,
            responses=responses(GameHistory, "the turns of this game", 422))
def history(services: ServicesDep) -> dict:
    """``{"game", "turns": [{"photo", "state", "plan", "inferred", "outcome", ...}], "events"}``."""
    return services.game.history_json()


@router.post("/new", dependencies=[Authorized], response_model=None,
             responses=responses(Game, "the game after it", 400, 401, 409, 422))
def new_game(body: NewGame, services: ServicesDep) -> dict:
    return services.game.control("new", breaker=body.breaker)


@router.post("/group", dependencies=[Authorized], response_model=None,
             responses=responses(Game, "the game after it", 400, 401, 409, 422))
def set_group(body: SetGroup, services: ServicesDep) -> dict:
    return services.game.control("group", group=body.group)


@router.post("/turn", dependencies=[Authorized], response_model=None,
             responses=responses(Game, "the game after it", 400, 401, 409, 422))
def set_turn(body: SetTurn, services: ServicesDep) -> dict:
    return services.game.control("turn", player=body.player)


@router.post("/ball-in-hand", dependencies=[Authorized], response_model=None,
             responses=responses(Game, "the game after it", 400, 401, 409, 422))
def ball_in_hand(body: BallInHand, services: ServicesDep) -> dict:
    """The person fouled: ``player`` (the robot) has ball in hand; its next plan places it."""
    return services.game.control("ball_in_hand", player=body.player, kitchen=body.kitchen)


@router.post("/end", dependencies=[Authorized], response_model=None,
             responses=responses(Game, "the game after it", 400, 401, 409, 422))
def end(body: EndGame, services: ServicesDep) -> dict:
    return services.game.control("end", result=body.result)


@router.post("/take-shot", dependencies=[Authorized], response_model=None,
             responses=responses(Game, "the game after it", 400, 401, 409, 422))
def take_shot(body: TakeShot, services: ServicesDep) -> dict:
    """Press take shot (the virtual robot's button). Off the robot's turn the press needs
    ``confirm``: it then becomes the robot's turn. A real board's button is on the machine."""
    keeper = services.game
    if keeper.match.over:
        raise BadInput(f"the game is over: the robot {keeper.match.result}",
                       hint="start a new game", code="game_over")
    if keeper.match.turn != "robot":
        if not body.confirm:
            raise BadInput(f"it is the {keeper.match.turn}'s turn, not the robot's",
                           hint="confirm to let the robot shoot anyway", code="not_robot_turn")
        keeper.control("turn", player="robot")
    if services.robot is None:
        raise BadInput("there is no virtual robot: the server drives a real board",
                       hint="press take shot on the machine itself", code="no_robot")
    _free_machine(services.robot)
    services.robot.press("shot")
    return {"pressed": "shot", "game": keeper.to_json()}
