"""The server's game against a person: one :class:`physics.match.Match`, its history on disk,
and the robot's turns of the pipeline.

:class:`GameKeeper` is what the pipeline asks at the robot's turn (a shot request, from the
machine's button or the virtual robot's) and what the game routes (``app.server.routes.game``)
change:

- ``plan_turn(balls, item)``: the photo's table state is compared with the table the robot
  last shot from (``Match.observe``: pots, groups, a missing cue ball, the eight), then the plan
  is made for the match (the robot's group; ball in hand → the plan's ``place``). A plan with a
  placement is not sent: the person places the cue ball on the spot and presses take shot
  again. That photo confirms the placement when the cue ball lies within ``PLACE_TOLERANCE`` of
  the spot (the planned shot is sent, aimed from where the ball really lies); otherwise the plan
  is remade from where it lies.
- ``played(what, before, out, after)``: the virtual robot's stroke with its outcome in full:
  the robot's shot is judged at once and the turn passes when it missed or fouled.
- the user's controls: new game, who breaks, the robot's group, whose turn, ball in hand, end.

Every change is written whole to ``<run>/game-NNN-history.json`` (``NNN`` the game's number):
the game's state with its score and every turn — photo, table state, plan (a summary and its
file), what was inferred — and published as a ``game`` event.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from app.server.events import EventHub
from app.server.storage import RunStore
from physics import robot, table_state
from physics.errors import BadInput
from physics.match import Match, Outcome
from physics.params import Params

PLACE_TOLERANCE = 0.02  # m: a placed cue ball this close to the spot confirms the placement
PLAN_SUMMARY = ("shot", "score", "success_probability", "intent", "predicted", "place",
                "called_pocket", "message", "on_eight", "group")  # fmt: skip


class GameKeeper:
    def __init__(self, store: RunStore, hub: EventHub, params: Params):
        self.store, self.hub, self.params = store, hub, params
        self.match = Match(rules=params.planner.game)
        self.lock = threading.RLock()
        self.pending_place: dict | None = None  # {"spot", "plan", "item"} awaiting the person
        self.history: list[dict] = []  # the robot's turns of this game
        # A game against a person was started or set on the dashboard: the robot's plans are
        # then made in game mode (a miss hands the table over: safeties), even on the virtual
        # robot, whose planner otherwise plays alone (practice).
        self.against_person = False
        # Counts every change published: a client keeps the state with the highest, so an answer
        # that left before a change (take shot, while the shot was played) cannot undo it.
        self.version = 0

    # -- the pipeline's side ------------------------------------------------------------------
    def planning(self) -> tuple[str, None]:
        """(group, record) for a plan that is not a turn (an uploaded photo): the robot's group."""
        return self.match.group, None

    def plan_turn(self, balls: np.ndarray, item: str, planner) -> dict:
        """The robot's turn from the photo's table state ``balls``: infer, plan, remember."""
        with self.lock:
            m = self.match
            if m.over:
                raise BadInput(f"the game is over: the robot {m.result} ({m.reason})",
                               hint="start a new game on the dashboard", code="game_over")
            entry: dict = {"item": item, "time": time.time(), "photo": self._photo(item),
                           "state": table_state.to_json(balls)}  # fmt: skip
            pending, self.pending_place = self.pending_place, None
            if pending is not None:
                plan = self._placed(balls, pending, planner, entry)
            else:
                inferred = m.observe(balls)
                entry["inferred"] = inferred
                if self.history:
                    self.history[-1]["outcome"] = {k: inferred.get(k) for k in
                                                   ("robot_pocketed", "opponent_pocketed")}
                if m.over:
                    entry["result"] = m.result
                    self._record(entry)
                    raise BadInput(f"the game is over: the robot {m.result} ({m.reason})",
                                   hint="start a new game on the dashboard", code="game_over")
                plan = self._plan(planner, balls)
                if plan.get("place") is not None and plan.get("shot") is not None:
                    self.pending_place = {"spot": plan["place"], "plan": plan, "item": item}
                    plan = {**plan, "awaiting_place": True}
            entry["plan"] = {k: plan.get(k) for k in PLAN_SUMMARY}
            entry["plan_file"] = f"{item}-plan.json"
            if not plan.get("awaiting_place") and plan.get("shot") is not None:
                m.robot_shot(balls, plan)
            self._record(entry)
            return plan

    def played(self, what: str, before: np.ndarray, out, after: np.ndarray) -> None:
        """The virtual robot's stroke was played (``out`` the simulator's result, ``after`` the
        table it left): the robot's shot of this game is judged at once (``Match.robot_played``)
        and the turn handed over when it missed or fouled. A real board has no such report: its
        shot is judged from the next photo."""
        if what != "shot":
            return
        with self.lock:
            turn = self.match.robot_played(before, Outcome.of(out), after, self.params)
            if turn is None:
                return
            shot = next((h for h in reversed(self.history) if "plan" in h), None)
            if shot is not None:
                shot["outcome"] = {k: turn.get(k) for k in
                                   ("pocketed", "scratch", "foul", "reason", "turn_to",
                                    "ball_in_hand", "result")}  # fmt: skip
            self._record({"played": turn, "time": time.time()}, turn=False)

    def _placed(self, balls: np.ndarray, pending: dict, planner, entry: dict) -> dict:
        """The photo after the person placed the cue ball for the robot's ball in hand."""
        spot = np.asarray(pending["spot"], float)
        if np.isnan(balls[0, 0]):  # not placed yet: the spot is still awaited
            self.pending_place = pending
            entry["placement"] = {"spot": pending["spot"], "distance": None, "confirmed": False,
                                  "detail": "no cue ball on the table yet"}  # fmt: skip
            return {**pending["plan"], "awaiting_place": True}
        off = float(np.linalg.norm(balls[0] - spot))
        within = off <= PLACE_TOLERANCE
        entry["placement"] = {"spot": pending["spot"], "distance": off,
                              "confirmed": bool(within)}  # fmt: skip
        self.match.ball_in_hand, self.match.kitchen = None, False
        if within:
            plan = dict(pending["plan"])
            s = plan["shot"]
            plan["shot"] = robot.shot(balls[0], s["angle"], int(s["power"]), self.params).to_json()
            plan["placement_check"] = {"distance": off, "confirmed": True}
            return plan
        plan = self._plan(planner, balls)
        return {**plan, "placement_check": {"distance": off, "confirmed": False}}

    def _plan(self, planner, balls: np.ndarray) -> dict:
        """The robot's plan for the match: its group, its rules, ball in hand; in game mode once
        a game against a person runs (else the planner's own mode)."""
        practice = False if self.against_person else None
        return planner.plan(balls, self.match.group, self.match, practice=practice)

    # -- the user's controls ------------------------------------------------------------------
    def control(self, action: str, **values) -> dict:
        """Apply one of the user's controls to the match; the game's state."""
        with self.lock:
            m = self.match
            if action in ("new", "group", "turn", "ball_in_hand"):
                self.against_person = True
            if action == "new":
                self.history, self.pending_place = [], None
                m.new_game(values.get("breaker", "robot"))
            elif action == "group":
                m.set_group(values["group"])
            elif action == "turn":
                m.set_turn(values["player"])
            elif action == "ball_in_hand":
                self.pending_place = None
                m.ball_in_hand_to(values.get("player", "robot"), bool(values.get("kitchen")))
            elif action == "end":
                if m.over:
                    raise BadInput("the game is already over", hint="start a new game")
                m.end(values["result"])
            else:
                raise BadInput(f"unknown game control {action!r}", hint="see /docs")
            self._record({"control": action, "values": values, "time": time.time()},
                         turn=False)  # fmt: skip
            return self.to_json()

    # -- state and history --------------------------------------------------------------------
    def to_json(self) -> dict:
        with self.lock:
            out = self.match.to_json()
            out["place"] = self.pending_place["spot"] if self.pending_place else None
            last = next((h for h in reversed(self.history) if "plan" in h), None)
            out["called_pocket"] = last["plan"].get("called_pocket") if last else None
            out["robot_turns"] = len(self.history)
            out["history_file"] = self._history_name()
            out["version"] = self.version
            out["mode"] = "game" if self.against_person else "practice"
            return out

    def history_json(self) -> dict:
        with self.lock:
            return {"game": self.to_json(), "turns": list(self.history),
                    "events": list(self.match.turns)}

    def _history_name(self) -> str:
        return f"game-{self.match.game:03d}-history.json"

    def _record(self, entry: dict, turn: bool = True) -> None:
        if turn:
            self.history.append(entry)
        self.version += 1
        self.store.save_json(f"game-{self.match.game:03d}", "history", self.history_json())
        self.hub.publish("game", game=self.to_json())

    def _photo(self, item: str) -> str | None:
        for suffix in (".jpg", ".png"):
            if self.store.path(f"{item}-photo{suffix}") is not None:
                return f"/api/photo/{item}-photo{suffix}"
        return None
