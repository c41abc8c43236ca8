"""Game rules as plug-ins: the :class:`Rules` contract, one module per game, one registry.

A rules module (see :mod:`physics.rules.eight_ball`) is a module whose names satisfy
:class:`Rules`; the planner (:mod:`physics.planner`), the game record (:mod:`physics.game`),
self-play and the virtual robot use nothing else of it. ``get(name)`` is the one registry; the
game played is chosen in one place, the ``planner.game`` setting of ``Params`` (``DEFAULT``).

Adding a game is one module and one line: write ``physics/rules/nine_ball.py`` with the names
below, add it to ``REGISTRY`` (or call :func:`register`), and set ``planner.game``;
``tests/planner/test_rules.py`` checks a module against the contract.

Conventions shared by every function: ball ids 0 (cue) to 15; ``present (16,)`` bool, the balls
on the table before the shot; batch arrays have the shot axis first; a *group* is one of
``GROUPS`` (the first, e.g. ``"open"``, means no group assigned yet).
"""

from __future__ import annotations

from types import ModuleType
from typing import Protocol, runtime_checkable

import numpy as np

from physics.errors import BadInput
from physics.params import Params, Planner
from physics.rules import eight_ball


class Verdict(Protocol):
    """The rules' judgement of N shots; every field an ``(N,)`` array."""

    reason: np.ndarray  # int, index into the module's REASONS; 0 for a legal shot
    foul: np.ndarray  # bool
    scratch: np.ndarray  # bool: the cue ball pocketed
    own_pots: np.ndarray  # int: the shooter's balls pocketed
    win: np.ndarray  # bool: the shot wins the game
    loss: np.ndarray  # bool: the shot loses it
    success: np.ndarray  # bool: legal, pots an own ball or wins: the visit goes on
    score: np.ndarray  # float: weighted outcome (weights in params.planner), no position play


@runtime_checkable
class Rules(Protocol):
    """What a rules module provides (module-level names)."""

    GROUPS: tuple[str, ...]  # the groups a player may have; GROUPS[0] is the unassigned one
    CUE: int  # the cue ball's id
    FINAL_BALL: int  # the ball whose pot ends the game (the eight in 8-ball)
    REASONS: tuple[str, ...]  # Verdict.reason → words

    def targets(self, present: np.ndarray, group: str) -> frozenset[int]:
        """Balls the cue ball may legally touch first."""
        ...

    def on_final(self, present: np.ndarray, group: str) -> bool:
        """True when the shooter's only legal ball is ``FINAL_BALL``."""
        ...

    def judge(self, outcome, present: np.ndarray, group: str, params: Params) -> Verdict:
        """Judge N simulated shots: ``outcome`` has ``first_contact (N,)``, ``pocket (N, 16)``
        (pocket index or -1) and ``cushion_after_contact (N,)``."""
        ...

    def next_targets(self, final: np.ndarray, pocket: np.ndarray, foul: np.ndarray,
                     group: str) -> np.ndarray:  # fmt: skip
        """``(N, 16)`` bool: the balls the shooter may pot on the next shot of the visit after
        each of N shots (``final (N, 16, 2)``, ``pocket (N, 16)``, ``foul (N,)``)."""
        ...

    def opponent_targets(self, final: np.ndarray, group: str) -> np.ndarray:
        """``(N, 16)`` bool: the balls the opponent may pot when the visit ends after each of N
        shots (``final (N, 16, 2)``)."""
        ...

    def other_group(self, group: str) -> str:
        """The opponent's group when the shooter has ``group``."""
        ...

    def group_after(self, group: str, pocketed, foul: bool) -> str:
        """The shooter's group after a shot that pocketed ``pocketed`` (ball ids)."""
        ...

    def winner(self, pocketed, foul: bool, present: np.ndarray, group: str,
               on_break: bool) -> bool | None:  # fmt: skip
        """The end of a game: None while it goes on after a shot that pocketed ``pocketed``
        (ball ids) from the table ``present`` by a shooter of ``group``; else True when the
        shooter has won, False when they have lost."""
        ...


MEMBERS = tuple(sorted({*Rules.__annotations__,
                        *(n for n, v in vars(Rules).items() if callable(v) and n[0] != "_")}))
DEFAULT: str = Planner.game  # the game played unless params say otherwise
REGISTRY: dict[str, ModuleType] = {"eight_ball": eight_ball}


def register(name: str, module: ModuleType) -> None:
    """Add a rules module to the registry; it must satisfy :class:`Rules`."""
    if not isinstance(module, Rules):
        missing = ", ".join(n for n in MEMBERS if not hasattr(module, n))
        raise TypeError(f"rules module {module.__name__} lacks {missing} (see physics.rules.Rules)")
    REGISTRY[name] = module


def get(name: str = DEFAULT) -> Rules:
    """The rules module of game ``name``."""
    try:
        return REGISTRY[name]  # type: ignore[return-value]
    except KeyError:
        raise BadInput(
            f"unknown game {name!r}", hint=f"known games: {', '.join(sorted(REGISTRY))}"
        ) from None
