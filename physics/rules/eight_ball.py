"""Rules of 8-ball as small predicates over a batch of simulated shots.

Ball ids: 0 cue, 1-7 solids, 8 the eight, 9-15 stripes. A *group* is ``"open"`` (no group
assigned yet), ``"solids"`` or ``"stripes"``. The rules (WPA 8-ball, without called pockets:
the planner only counts what the simulation says drops):

- legal first contact: a ball of the own group; on an open table any object ball but the eight;
  the eight once the own group is cleared ("on the eight");
- after the first contact some ball must be pocketed or reach a cushion;
- the cue ball must not be pocketed (scratch) and must touch a ball;
- pocketing the eight before being on it, or with a foul, loses the game; pocketing it legally
  while on it wins;
- a shot *succeeds* when it is legal and pockets an own-group ball (or wins); the visit goes on.

Decisions left open by the design: on an open table every non-eight ball counts as "own" for
the shot; potting an opponent's ball with a legal shot is no foul but scores
``planner.weight_opponent_pot`` (it helps the opponent). Every weight lives in ``params.planner``.
Each predicate takes arrays with the shot axis first and returns one value per shot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physics.params import Params

GROUPS = ("open", "solids", "stripes")
CUE, EIGHT = 0, 8
FINAL_BALL = EIGHT  # the ball whose pot ends the game
SOLIDS = tuple(range(1, 8))
STRIPES = tuple(range(9, 16))

# Reason codes of a verdict, by priority when several apply.
LEGAL, NO_CONTACT, WRONG_BALL, NO_RAIL, SCRATCH, EIGHT_EARLY = range(6)
REASONS = (
    "legal",
    "cue ball touched no ball",
    "first contact not a legal ball",
    "no ball reached a cushion or pocket after contact",
    "cue ball pocketed (scratch)",
    "eight pocketed before its turn",
)


def group_balls(group: str) -> tuple[int, ...]:
    """Object balls that count as the shooter's own in ``group`` (eight excluded)."""
    if group == "solids":
        return SOLIDS
    if group == "stripes":
        return STRIPES
    return SOLIDS + STRIPES


def other_group(group: str) -> str:
    return {"solids": "stripes", "stripes": "solids"}.get(group, "open")


def on_final(present: np.ndarray, group: str) -> bool:
    """True when the shooter's only legal ball is the eight (own group cleared)."""
    present = np.asarray(present, bool)
    return not any(present[b] for b in group_balls(group))


def targets(present: np.ndarray, group: str) -> frozenset[int]:
    """Balls the cue ball may legally touch first."""
    present = np.asarray(present, bool)
    own = [b for b in group_balls(group) if present[b]]
    if own:
        return frozenset(own)
    return frozenset([EIGHT]) if present[EIGHT] else frozenset()


# --- predicates over a batch (shot axis first) ---------------------------------------------


def touched_a_ball(first_contact: np.ndarray) -> np.ndarray:
    return np.asarray(first_contact) >= 0


def legal_first_contact(first_contact: np.ndarray, legal: frozenset[int]) -> np.ndarray:
    return (
        np.isin(np.asarray(first_contact), sorted(legal))
        if legal
        else np.zeros(np.shape(first_contact), bool)
    )


def rail_or_pot_after_contact(cushion_after: np.ndarray, pocket: np.ndarray) -> np.ndarray:
    return np.asarray(cushion_after, bool) | (np.asarray(pocket)[:, 1:] >= 0).any(axis=1)


def scratched(pocket: np.ndarray) -> np.ndarray:
    return np.asarray(pocket)[:, CUE] >= 0


def eight_down(pocket: np.ndarray) -> np.ndarray:
    return np.asarray(pocket)[:, EIGHT] >= 0


def pots(pocket: np.ndarray, balls: tuple[int, ...]) -> np.ndarray:
    """How many of ``balls`` each shot pockets."""
    if not balls:
        return np.zeros(len(pocket), int)
    return (np.asarray(pocket)[:, list(balls)] >= 0).sum(axis=1)


@dataclass(frozen=True)
class Verdict:
    """The rules' judgement of N shots; every field is an ``(N,)`` array."""

    reason: np.ndarray  # int, index into REASONS; LEGAL (0) for a legal shot
    foul: np.ndarray  # bool
    scratch: np.ndarray  # bool
    own_pots: np.ndarray  # int
    opponent_pots: np.ndarray  # int
    win: np.ndarray  # bool
    loss: np.ndarray  # bool
    success: np.ndarray  # bool: legal, pots an own ball or wins, does not lose
    score: np.ndarray  # float: weighted outcome, without position play


def judge(outcome, present: np.ndarray, group: str, params: Params) -> Verdict:
    """Judge simulated shots. ``outcome`` has ``first_contact (N,)``, ``pocket (N, 16)`` and
    ``cushion_after_contact (N,)``; ``present (16,)`` are the balls on the table before the shot.
    """
    first = np.asarray(outcome.first_contact)
    pocket = np.asarray(outcome.pocket)
    final = on_final(present, group)
    legal = targets(present, group)

    reason = np.full(len(first), LEGAL)
    for code, ok in (
        (NO_RAIL, rail_or_pot_after_contact(outcome.cushion_after_contact, pocket)),
        (WRONG_BALL, legal_first_contact(first, legal)),
        (NO_CONTACT, touched_a_ball(first)),
        (SCRATCH, ~scratched(pocket)),
    ):
        reason = np.where(ok, reason, code)
    foul = reason != LEGAL
    eight = eight_down(pocket)
    early = eight & (not final)
    reason = np.where(early & ~foul, EIGHT_EARLY, reason)
    win = eight & final & ~foul
    loss = eight & ~win
    own = pots(pocket, group_balls(group))
    opponent = pots(pocket, group_balls(other_group(group)) if group != "open" else ())
    success = ~foul & ~loss & ((own > 0) | win)
    w = params.planner
    score = (
        w.weight_pot * np.where(foul, 0, own)
        + w.weight_opponent_pot * opponent
        + w.weight_foul * foul
        + w.weight_scratch * scratched(pocket)
        + w.weight_win * win
        + w.weight_loss * loss
    )
    return Verdict(
        reason=reason,
        foul=foul,
        scratch=scratched(pocket),
        own_pots=own,
        opponent_pots=opponent,
        win=win,
        loss=loss,
        success=success,
        score=score.astype(float),
    )


def group_after(group: str, pocketed, foul: bool) -> str:
    """The shooter's group after a shot that pocketed ``pocketed`` (ball ids): an open table is
    assigned by the first legal shot that pots balls of one group only."""
    if group != "open" or foul:
        return group
    solids = any(b in SOLIDS for b in pocketed)
    stripes = any(b in STRIPES for b in pocketed)
    if solids != stripes:
        return "solids" if solids else "stripes"
    return "open"


def winner(pocketed, foul: bool, present: np.ndarray, group: str, on_break: bool) -> bool | None:
    """The end of the game after a shot that pocketed ``pocketed`` (ball ids) from the table
    ``present`` by a shooter of ``group``: None while the eight stays up; True when the shooter
    wins (the eight pocketed legally while on it, not on the break), False when they lose."""
    if EIGHT not in pocketed:
        return None
    was_on = not on_break and group != "open" and on_final(present, group)
    return bool(was_on and not foul)


def next_targets(final: np.ndarray, pocket: np.ndarray, foul: np.ndarray, group: str) -> np.ndarray:
    """``(N, 16)`` bool: the balls the shooter may pot on the next shot of the visit, after each
    of N shots (``final (N, 16, 2)``, ``pocket (N, 16)``, ``foul (N,)``); the eight once the
    group is cleared."""
    final = np.asarray(final, float)
    pocket = np.asarray(pocket)
    on_table = ~np.isnan(final[..., 0])
    ids = np.arange(16)
    solid = np.isin(ids, SOLIDS)
    stripe = np.isin(ids, STRIPES)
    if group == "open":
        got_solid = (pocket[:, list(SOLIDS)] >= 0).any(axis=1) & ~np.asarray(foul, bool)
        got_stripe = (pocket[:, list(STRIPES)] >= 0).any(axis=1) & ~np.asarray(foul, bool)
        own = np.where(
            (got_solid & ~got_stripe)[:, None], solid,
            np.where((got_stripe & ~got_solid)[:, None], stripe, solid | stripe),
        )  # fmt: skip
    else:
        own = np.broadcast_to(solid if group == "solids" else stripe, on_table.shape)
    mask = own & on_table
    cleared = ~mask.any(axis=1)
    mask = mask.copy()
    mask[:, EIGHT] = cleared & on_table[:, EIGHT]
    return mask


def opponent_targets(final: np.ndarray, group: str) -> np.ndarray:
    """``(N, 16)`` bool: the balls the opponent may pot when the shooter's visit ends after each
    of N shots (``final (N, 16, 2)``): the other group's balls on the table (any object ball but
    the eight on an open table), the eight once those are cleared."""
    final = np.asarray(final, float)
    nothing = np.full(final.shape[:2], -1)
    return next_targets(final, nothing, np.zeros(len(final), bool), other_group(group))
