"""What a record shows, and what of it a fit compares: the informative features.

Multi-ball outcomes are chaotic, so a record's data are where the cue ball and the ball it
touched first stop (a pocketed ball counts as resting at its pocket, a ball the simulation
touches but the photo shows unmoved as resting where it was), four numbers in m; they also
score first contact and balls dropped. Secondary balls are left out. Besides, the aim the photo
implies (the line of centres at the first contact, from the first object ball's displacement)
seeds each record's aim search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from physics.params import Params
from physics.records import ShotRecord, _moved


@dataclass
class Observed:
    """What a record shows, prepared once."""

    rec: ShotRecord
    moved: np.ndarray  # (16,) bool
    pocketed: frozenset  # balls present before and absent after
    angle: float
    power: int | None  # None: known speed
    log_anchor: float | None  # log of the known speed


def prepare(records: list[ShotRecord]) -> list[Observed]:
    out = []
    for r in records:
        gone = ~np.isnan(r.before[:, 0]) & np.isnan(r.after[:, 0])
        out.append(Observed(
            rec=r, moved=_moved(r.before, r.after), pocketed=frozenset(np.flatnonzero(gone)),
            angle=r.angle, power=None if r.speed is not None else r.power,
            log_anchor=None if r.speed is None else math.log(r.speed),
        ))  # fmt: skip
    return out


def table_pockets(params: Params) -> np.ndarray:
    L, W = params.table.length, params.table.width
    return np.array([[0, 0], [L / 2, 0], [L, 0], [L, W], [L / 2, W], [0, W]], float)


def nominal_speed(obs_or_rec, params: Params) -> float:
    """The launch speed a record's shot was sent with: its known speed, or its power's."""
    rec = obs_or_rec.rec if isinstance(obs_or_rec, Observed) else obs_or_rec
    return rec.speed if rec.speed is not None else params.power_speed(rec.power)


def _resting(pos, pocket, ref, pockets):
    """A ball's position with a pocketed one at its pocket (``pocket`` −1: the pocket nearest
    ``ref``, for a ball the photo does not show)."""
    if not np.isnan(pos[0]):
        return pos
    if pocket >= 0:
        return pockets[pocket]
    return pockets[np.argmin(np.linalg.norm(pockets - ref, axis=1))]


def features(final, pocket, first, obs: Observed, pockets) -> tuple[np.ndarray, list]:
    """Residuals (S, 4) in m — cue ball, first object ball — of S simulated shots of one record
    (``final`` (S, 16, 2), ``pocket`` (S, 16), ``first`` (S,)) against the record, and each
    shot's outcome key (first contact, cue and object ball dropped)."""
    r = obs.rec
    res = np.zeros((len(first), 4))
    keys = []
    movers = np.flatnonzero(obs.moved[1:]) + 1
    for s in range(len(first)):
        f = int(first[s])
        cb_sim = _resting(final[s, 0], pocket[s, 0], r.after[0], pockets)
        cb_obs = _resting(r.after[0], -1, cb_sim, pockets)
        res[s, :2] = cb_sim - cb_obs
        if f >= 1:
            ob_sim = _resting(final[s, f], pocket[s, f], r.after[f], pockets)
            ob_obs = r.before[f] if not obs.moved[f] else _resting(r.after[f], -1, ob_sim, pockets)
            res[s, 2:] = ob_sim - ob_obs
        elif len(movers):
            # The simulated cue ball touches nothing, the photo shows the nearest mover moved.
            g = movers[np.argmin(np.linalg.norm(r.before[movers] - r.before[0], axis=1))]
            res[s, 2:] = r.before[g] - _resting(r.after[g], -1, r.before[g], pockets)
        keys.append((f, bool(pocket[s, 0] >= 0), bool(f >= 1 and pocket[s, f] >= 0)))
    return res, keys


def implied_aim(obs: Observed, params: Params) -> float | None:
    """The aim offset (rad) that the photo implies for a shot whose cue ball went straight to
    a ball that moved (a centre-struck cue ball runs straight until its first contact, and the
    object ball leaves along the line of centres): the mover nearest the shot line, its
    displacement taken as that line. None when no object ball moved."""
    r = obs.rec
    movers = np.flatnonzero(obs.moved[1:]) + 1
    seen = [b for b in movers if not np.isnan(r.after[b, 0])]
    if not seen:
        return None
    d = np.array([math.cos(obs.angle), math.sin(obs.angle)])
    rel = r.before[seen] - r.before[0]
    ahead = rel @ d
    side = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])
    cost = np.where(ahead > 0, side, np.inf)
    if not np.isfinite(cost.min()):
        return None
    b = seen[int(np.argmin(cost))]
    move = r.after[b] - r.before[b]
    normal = move / max(np.hypot(*move), 1e-9)
    contact = r.before[b] - 2 * params.ball.radius * normal
    aim = math.atan2(*(contact - r.before[0])[::-1])
    off = (aim - obs.angle + math.pi) % (2 * math.pi) - math.pi
    return off if abs(off) < math.radians(3.0) else None
