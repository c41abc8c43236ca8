"""A game of 8-ball between the robot and a person, across turns: the one game model of the
virtual robot, the real board and two-player self-play.

:class:`Match` holds what a referee would: who broke, whether the table is open, the robot's
group, whose turn it is, who has ball in hand (and whether only behind the head string), the
result and the score over games, and the history of every turn.

It learns in two ways:

- :meth:`Match.shot` — a shot whose outcome is known in full (self-play, the virtual table):
  the rules (``physics.rules``) judge it; fouls give the other player ball in hand, a shot that
  pots an own ball keeps the visit going, the first legal pot on an open table assigns the
  groups, the eight ends the game (won when the shooter was on it and did not foul, else lost).
- :meth:`Match.robot_played` — the robot's own shot played where its outcome is known in full
  (the virtual robot's table): judged like :meth:`Match.shot` at once, so the robot's turn ends
  when it misses or fouls, and the dashboard says whose turn it is before the next photo.
- :meth:`Match.observe` — the table state at the robot's turn (a photo), compared with the
  table the robot last shot from (or, after :meth:`Match.robot_played`, the table its shot
  left: every ball gone since is then the person's). What it can infer (decisions, since two
  photos cannot show everything): a missing cue ball means the person scratched (ball in
  hand for the robot); gone balls the robot's shot was predicted to pot, or of the robot's
  group, are the robot's, the rest the person's; on an open table the first pots of one group
  assign the groups; the eight gone is the robot's win when the robot was on it and shot at
  it, else the person's pot (won by the person when their group was cleared, else lost by
  them).

Whatever it cannot see, the user sets or corrects (:meth:`new_game`, :meth:`set_group`,
:meth:`set_turn`, :meth:`ball_in_hand_to`, :meth:`end`).

The break: a scratch on the break gives the other player ball in hand behind the head string
(``KITCHEN_AFTER_BREAK_SCRATCH``, WPA), the eight pocketed on the break is re-spotted (the
breaker's usual choice) and the table stays open after the break whatever dropped.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from physics import rules, table_state
from physics.errors import BadInput

PLAYERS = ("robot", "opponent")
RESULTS = ("won", "lost")  # from the robot's side
KITCHEN_AFTER_BREAK_SCRATCH = True  # WPA: ball in hand behind the head string after it


def other(player: str) -> str:
    return "opponent" if player == "robot" else "robot"


def _player(name: str) -> str:
    if name not in PLAYERS:
        raise BadInput(f"unknown player {name!r}", hint=f"use one of {', '.join(PLAYERS)}")
    return name


@dataclass(frozen=True)
class Outcome:
    """A shot's outcome as the rules read it (one shot of ``physics.simulate``)."""

    pocket: np.ndarray  # (16,) pocket of each ball, -1 for none
    first_contact: int  # the ball the cue ball touched first, -1 for none
    cushion_after_contact: bool

    def batch(self):
        """The outcome as a batch of one, the form ``Rules.judge`` takes."""
        from types import SimpleNamespace

        return SimpleNamespace(pocket=np.asarray(self.pocket)[None],
                               first_contact=np.array([self.first_contact]),
                               cushion_after_contact=np.array([self.cushion_after_contact]))

    @classmethod
    def of(cls, sim, i: int = 0) -> Outcome:
        """Shot ``i`` of a simulator result."""
        return cls(np.asarray(sim.pocket[i]), int(sim.first_contact[i]),
                   bool(sim.cushion_after_contact[i]))


@dataclass
class Match:
    """One game at a time between the robot and a person (``opponent``); the score over games.

    ``group`` is the robot's group (``"open"`` until assigned); ``turn`` the player to shoot;
    ``ball_in_hand`` the player who may place the cue ball (None: play it where it lies), only
    behind the head string when ``kitchen``."""

    rules: str = rules.DEFAULT
    breaker: str = "robot"
    group: str = "open"
    turn: str = "robot"
    broken: bool = False  # the break has been played
    ball_in_hand: str | None = None
    kitchen: bool = False
    result: str | None = None  # "won" / "lost" from the robot's side, None while playing
    reason: str = ""  # how the game ended
    game: int = 1  # the number of this game in the match
    score: dict = field(default_factory=lambda: {"robot": 0, "opponent": 0})
    turns: list[dict] = field(default_factory=list)
    last: np.ndarray | None = None  # (16, 2) the table the robot last shot from (observe)
    expected: dict | None = None  # the robot's last shot: its predicted outcome (observe)
    settled: bool = False  # the robot's last shot was judged in full (``robot_played``): every
    #                        ball gone by the next photo is the person's

    def __post_init__(self) -> None:
        _player(self.breaker)
        self.turn = self.breaker

    # -- what the planner needs -----------------------------------------------------------------
    @property
    def over(self) -> bool:
        return self.result is not None

    @property
    def robot_in_hand(self) -> bool:
        return self.ball_in_hand == "robot" and not self.over

    def group_of(self, player: str) -> str:
        return self.group if player == "robot" else rules.get(self.rules).other_group(self.group)

    def on_eight(self, balls, player: str = "robot") -> bool:
        g = self.group_of(player)
        if g == rules.get(self.rules).GROUPS[0]:
            return False
        return rules.get(self.rules).on_final(~np.isnan(np.asarray(balls)[:, 0]), g)

    # -- the user's controls --------------------------------------------------------------------
    def new_game(self, breaker: str = "robot") -> None:
        """A fresh rack; the score is kept."""
        _player(breaker)
        if self.turns or self.broken:
            self.game += 1
        self.breaker, self.turn, self.group = breaker, breaker, "open"
        self.broken, self.ball_in_hand, self.kitchen = False, None, False
        self.result, self.reason, self.turns = None, "", []
        self.last, self.expected, self.settled = None, None, False
        self._log("new_game", breaker=breaker)

    def set_group(self, group: str) -> None:
        """The robot's group, as the user says (``"open"`` re-opens the table)."""
        groups = rules.get(self.rules).GROUPS
        if group not in groups:
            raise BadInput(f"unknown group {group!r}", hint=f"use one of {', '.join(groups)}")
        self.group = group
        self.broken = True
        self._log("set_group", group=group)

    def set_turn(self, player: str) -> None:
        self.turn = _player(player)
        self._log("set_turn", player=player)

    def ball_in_hand_to(self, player: str = "robot", kitchen: bool = False) -> None:
        """``player`` may place the cue ball (e.g. "I fouled: ball in hand"); it is their turn."""
        self.ball_in_hand, self.kitchen, self.turn = _player(player), bool(kitchen), player
        self.broken = True
        self._log("ball_in_hand", player=player, kitchen=bool(kitchen))

    def end(self, result: str, reason: str = "set by the user") -> None:
        if result not in RESULTS:
            raise BadInput(f"unknown result {result!r}", hint="use won or lost (the robot's)")
        self._finish(result, reason)

    # -- shots whose outcome is known -----------------------------------------------------------
    def shot(self, shooter: str, before, outcome: Outcome, params) -> dict:
        """Record a shot of ``shooter`` from table ``before (16, 2)`` with a known outcome;
        returns the turn's record (``pocketed``, ``foul``, ``reason``, ``success``, ...)."""
        if self.over:
            raise BadInput("the game is over", hint="start a new game")
        _player(shooter)
        game_rules = rules.get(self.rules)
        before = np.asarray(before, float)
        present = ~np.isnan(before[:, 0])
        pocket = np.asarray(outcome.pocket)
        pocketed = [int(b) for b in np.flatnonzero(pocket >= 0) if b != game_rules.CUE]
        scratch = bool(pocket[game_rules.CUE] >= 0)
        shooter_group = self.group_of(shooter)
        turn = {"shooter": shooter, "pocketed": pocketed, "scratch": scratch,
                "placed": self.ball_in_hand == shooter}
        self.ball_in_hand, self.kitchen = None, False
        v = game_rules.judge(outcome.batch(), present, shooter_group, params)
        if not self.broken:  # the break: only a scratch fouls, the table stays open
            self.broken = True
            foul = scratch
            success = not foul and any(b != game_rules.FINAL_BALL for b in pocketed)
            final = game_rules.FINAL_BALL
            turn.update(kind="break", foul=foul, success=success,
                        reason=game_rules.REASONS[int(v.reason[0])] if scratch else "legal",
                        respot=[final] if final in pocketed else [])
            self._after(shooter, foul, success, KITCHEN_AFTER_BREAK_SCRATCH, turn)
            return turn
        foul, success = bool(v.foul[0]), bool(v.success[0])
        turn.update(kind="shot", foul=foul, success=success,
                    reason=game_rules.REASONS[int(v.reason[0])],
                    own_pots=int(v.own_pots[0]) + int(v.win[0]) if success else 0)
        won = game_rules.winner(pocketed, foul, present, shooter_group, False)
        if won is not None:
            robot_won = won == (shooter == "robot")
            how = "the eight pocketed legally" if won else f"the eight pocketed ({turn['reason']})"
            self._finish("won" if robot_won else "lost", f"{shooter}: {how}", turn)
            return turn
        if self.group == game_rules.GROUPS[0]:
            got = game_rules.group_after(self.group, pocketed, foul)
            if got != self.group:
                self.group = got if shooter == "robot" else game_rules.other_group(got)
                turn["assigned"] = {"robot": self.group}
        self._after(shooter, foul, success, False, turn)
        return turn

    def _after(self, shooter: str, foul: bool, success: bool, kitchen: bool, turn: dict) -> None:
        if foul:
            self.ball_in_hand, self.kitchen = other(shooter), kitchen
        self.turn = shooter if success and not foul else other(shooter)
        turn.update(turn_to=self.turn, ball_in_hand=self.ball_in_hand, kitchen=self.kitchen)
        self._log("turn", **turn)

    # -- the real board: what the photo at the robot's turn shows --------------------------------
    def robot_shot(self, balls, plan: dict | None) -> None:
        """The robot is about to shoot from ``balls`` with ``plan`` (the plan object): kept to
        compare the next photo with (or to judge the shot by, :meth:`robot_played`)."""
        self.last = np.asarray(balls, float).copy()
        self.expected = plan
        self.settled = False
        self.ball_in_hand, self.kitchen = None, False

    def robot_played(self, before, outcome: Outcome, after, params) -> dict | None:
        """The robot's shot from ``before`` was played with a known ``outcome`` (the virtual
        robot's table): judged at once (:meth:`shot`), so the turn passes when it misses or
        fouls; ``after`` (the table it left) is what the next photo is compared with, every
        ball gone since being the person's. None (nothing judged) when the robot was not
        shooting: the game over, a new game since, or a stroke the match did not send."""
        if self.over or self.last is None or self.settled or self.turn != "robot":
            return None
        turn = self.shot("robot", before, outcome, params)
        self.last = np.asarray(after, float).copy()
        self.expected, self.settled = None, True
        return turn

    def observe(self, balls) -> dict:
        """The table at the robot's turn (``(16, 2)``, the cue ball row NaN when not seen):
        infer what happened since the robot's last shot; returns the turn's record."""
        game_rules = rules.get(self.rules)
        balls = np.asarray(balls, float)
        if balls.shape != (16, 2):
            raise BadInput(f"table state must be (16, 2), got {balls.shape}", hint="16 balls")
        turn: dict = {"kind": "observed"}
        cue_seen = not np.isnan(balls[game_rules.CUE, 0])
        if self.over:
            return turn
        if self.last is None:
            if not self.broken and self.breaker == "opponent":  # the person's break is done
                self.broken = True
                if not cue_seen:
                    turn["reason"] = ("no cue ball on the table: the opponent scratched on the "
                                      "break, ball in hand behind the head string")
                    self.ball_in_hand_to("robot", kitchen=KITCHEN_AFTER_BREAK_SCRATCH)
            elif not cue_seen and self.broken:
                turn["reason"] = "no cue ball on the table: ball in hand"
                self.ball_in_hand_to("robot", kitchen=self.kitchen)
            self.turn = "robot"
            turn.update(ball_in_hand=self.ball_in_hand, kitchen=self.kitchen)
            self._log("observed", **turn)
            return turn
        self.broken = True
        before = ~np.isnan(self.last[:, 0])
        now = ~np.isnan(balls[:, 0])
        gone = [int(b) for b in np.flatnonzero(before & ~now) if b != game_rules.CUE]
        predicted = {int(b) for b, _ in ((self.expected or {}).get("predicted") or {})
                     .get("pocketed", [])}  # fmt: skip
        unassigned = game_rules.GROUPS[0]
        own = set(rules_group_balls(game_rules, self.group, self.last))
        robots = [] if self.settled else [
            b for b in gone if b in predicted or (self.group != unassigned and b in own)]
        persons = [b for b in gone if b not in robots]
        turn.update(robot_pocketed=robots, opponent_pocketed=persons)
        eight = game_rules.FINAL_BALL
        if eight in gone:
            robot_was_on = self.on_eight(self.last, "robot")
            if eight in robots and robot_was_on:
                self._finish("won", "robot: the eight pocketed legally", turn)
            else:
                person_on = self.group != unassigned and self.on_eight(balls, "opponent")
                self._finish("lost" if person_on else "won",
                             "opponent: the eight pocketed " + ("legally" if person_on
                                                                else "before its turn"), turn)
            return turn
        if self.group == unassigned:
            for shooter, pots in (("robot", robots), ("opponent", persons)):
                got = game_rules.group_after(unassigned, pots, False)
                if got != unassigned:
                    self.group = got if shooter == "robot" else game_rules.other_group(got)
                    turn["assigned"] = {"robot": self.group}
                    break
        if not cue_seen:
            self.ball_in_hand, self.kitchen = "robot", False
            turn["reason"] = "no cue ball on the table: the opponent scratched, ball in hand"
        elif self.ball_in_hand != "robot":  # the person's ball in hand was taken and played
            self.ball_in_hand, self.kitchen = None, False
        self.turn = "robot"
        turn.update(ball_in_hand=self.ball_in_hand)
        self._log("observed", **turn)
        return turn

    # -- bookkeeping -----------------------------------------------------------------------------
    def _finish(self, result: str, reason: str, turn: dict | None = None) -> None:
        self.result, self.reason = result, reason
        self.score["robot" if result == "won" else "opponent"] += 1
        self.ball_in_hand = None
        if turn is not None:
            turn.update(result=result, end=reason)
            self._log("turn", **turn)
        else:
            self._log("end", result=result, reason=reason)

    def _log(self, event: str, **data) -> None:
        self.turns.append({"event": event, "time": time.time(), "game": self.game, **data})

    def to_json(self) -> dict:
        return {
            "rules": self.rules, "game": self.game, "breaker": self.breaker,
            "group": self.group, "opponent_group": self.group_of("opponent"),
            "turn": self.turn, "broken": self.broken, "ball_in_hand": self.ball_in_hand,
            "kitchen": self.kitchen, "result": self.result, "reason": self.reason,
            "over": self.over, "score": dict(self.score), "turns": len(self.turns),
        }  # fmt: skip


def rules_group_balls(game_rules, group: str, balls) -> list[int]:
    """Ids of the object balls of ``group`` on table ``balls`` (the unassigned group: none)."""
    if group == game_rules.GROUPS[0]:
        return []
    present = ~np.isnan(np.asarray(balls)[:, 0])
    return sorted(b for b in game_rules.targets(np.ones(16, bool), group) if present[b])


def state_json(balls) -> list:
    return table_state.to_json(np.asarray(balls, float))
