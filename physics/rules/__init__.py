"""Game rules as plug-ins: one module per game, each made of small vectorised predicates.

A rules module exposes the same names (see :mod:`physics.rules.eight_ball`):
``GROUPS``, ``targets(present, group) -> frozenset``, ``on_final(present, group) -> bool`` and
``judge(outcome, present, group, params) -> Verdict`` over a batch of simulated shots.
``get(name)`` is the one registry; the planner, the game record and self-play use only it.
"""

from __future__ import annotations

from types import ModuleType

from physics.errors import BadInput
from physics.rules import eight_ball

REGISTRY: dict[str, ModuleType] = {"eight_ball": eight_ball}


def get(name: str = "eight_ball") -> ModuleType:
    """The rules module of game ``name``."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise BadInput(
            f"unknown game {name!r}", hint=f"known games: {', '.join(sorted(REGISTRY))}"
        ) from None
