"""The game record: what successive table states say about the game the robot is playing.

The robot sees the table only between shots. :meth:`GameRecord.observe` takes the next table
state and whose shot led to it; the object balls that disappeared since the previous state were
pocketed by that shot. From this the record

- assigns the groups after the first shot on an open table that pots balls of one group only
  (without a foul): the shooter gets that group, the other player the other;
- knows when the robot is on the eight (its group cleared);
- ends the game when the eight disappears: the shooter wins if they were on the eight and did not
  foul, otherwise loses.

Decisions: a foul cannot be seen in two table states, so the caller says so (``foul=True``,
e.g. after a scratch); the break is passed as ``shooter="break"`` and never assigns a group
(WPA: the table stays open after the break). A ball that reappears is taken as re-spotted and
noted in the history; the new state is believed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from physics import rules
from physics.errors import BadInput

SHOOTERS = ("robot", "opponent", "break")


@dataclass
class GameRecord:
    """One game from the robot's side. ``group`` is the robot's group."""

    rules: str = rules.DEFAULT  # the game's name in the physics.rules registry
    group: str | None = None  # None: the game's unassigned group (its GROUPS[0], "open")
    result: str | None = None  # None while playing, "won" or "lost"
    last: np.ndarray | None = None  # (16, 2) the last table state observed
    history: list[dict] = field(default_factory=list)

    def __post_init__(self) -> None:
        game_rules = rules.get(self.rules)
        if self.group is None:
            self.group = game_rules.GROUPS[0]
        if self.group not in game_rules.GROUPS:
            raise BadInput(
                f"unknown group {self.group!r}", hint=f"use one of {', '.join(game_rules.GROUPS)}"
            )

    @property
    def on_eight(self) -> bool:
        """True when the robot's group is assigned and cleared."""
        if self.last is None or self.group == rules.get(self.rules).GROUPS[0]:
            return False
        return rules.get(self.rules).on_final(~np.isnan(self.last[:, 0]), self.group)

    def targets(self) -> frozenset[int]:
        """Balls the robot may legally hit first in the last observed state."""
        if self.last is None:
            return frozenset()
        return rules.get(self.rules).targets(~np.isnan(self.last[:, 0]), self.group)

    def observe(self, balls, shooter: str = "robot", foul: bool = False) -> list[int]:
        """Record the next table state, reached by ``shooter``'s shot; returns the ids of the
        object balls that shot pocketed."""
        if shooter not in SHOOTERS:
            raise BadInput(f"unknown shooter {shooter!r}", hint=f"use one of {SHOOTERS}")
        balls = np.asarray(balls, float)
        if balls.shape != (16, 2):
            raise BadInput(f"table state must be (16, 2), got {balls.shape}", hint="16 balls")
        now = ~np.isnan(balls[:, 0])
        if self.last is None:
            self.last = balls.copy()
            self.history.append({"shooter": "start", "pocketed": []})
            return []
        before = ~np.isnan(self.last[:, 0])
        pocketed = [int(b) for b in np.flatnonzero(before & ~now) if b != 0]
        back = [int(b) for b in np.flatnonzero(~before & now) if b != 0]
        game_rules = rules.get(self.rules)
        event = {"shooter": shooter, "pocketed": pocketed, "foul": bool(foul)}
        if back:
            event["respotted"] = back
        if self.result is None:
            self._apply(game_rules, shooter, pocketed, foul, before, event)
        self.history.append(event)
        self.last = balls.copy()
        return pocketed

    def _apply(self, game_rules, shooter, pocketed, foul, before, event) -> None:
        shooter_group = self.group if shooter == "robot" else game_rules.other_group(self.group)
        shooter_wins = game_rules.winner(pocketed, foul, before, shooter_group, shooter == "break")
        if shooter_wins is not None:
            robot_wins = shooter_wins if shooter == "robot" else not shooter_wins
            if shooter == "break":
                robot_wins = False  # the eight on the break: re-rack, counted as not won
            self.result = "won" if robot_wins else "lost"
            event["result"] = self.result
            return
        unassigned = game_rules.GROUPS[0]
        if self.group == unassigned and shooter != "break":
            got = game_rules.group_after(unassigned, pocketed, foul)
            if got != unassigned:
                self.group = got if shooter == "robot" else game_rules.other_group(got)
                event["assigned"] = self.group

    def to_json(self) -> dict:
        return {
            "rules": self.rules,
            "group": self.group,
            "on_eight": self.on_eight,
            "result": self.result,
            "shots": len(self.history) - 1 if self.history else 0,
        }
