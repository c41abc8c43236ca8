"""Shot records: what the robot learns its table from (DESIGN.md, "Shot record").

One executed shot a line of a JSON Lines file::

    {"before": [[x, y] or null × 16], "shot": {"angle": a, "power": p}, "after": [...]}

``"speed"`` (m/s) may stand instead of, or beside, ``"power"`` where the launch speed is known;
extra keys anywhere are ignored. This module owns

- reading and validating any number of record files (:func:`read_records`): every bad line is
  reported as ``file:line: what is wrong (hint)``, never a traceback, and the good lines are kept;
- writing (:func:`record_json`, :func:`append_record`: the server appends one line a shot);
- the rule that leaves out a record whose after state cannot be this shot's outcome
  (:func:`outcome_problem`, returning the reason): a ball that reappeared after being pocketed,
  a full rack set up again, a cue ball that did not move, a ball moved that no shot near the one
  sent (aim ± ``FAN_ANGLE_DEG``, speed × ``FAN_SPEEDS``) would have touched.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from physics.errors import BadInput
from physics.params import Params

N_BALLS = 16
MOVE_TOL = 0.01  # m: a ball displaced less than this counts as not moved (vision noise, nudges)
FAN_ANGLE_DEG = (-1.5, -0.5, 0.0, 0.5, 1.5)  # aim offsets of the shots the rule tries, degrees
FAN_SPEEDS = (0.5, 0.75, 1.0, 1.3, 1.6)  # speed factors of the shots the rule tries
RACK_MIN_BALLS = 10  # a tight cluster of at least this many object balls is a rack
RACK_GAP = 0.006  # m: racked balls' nearest neighbour within 2 R + this
FORMAT_HINT = (
    'one JSON object a line: {"before": [[x, y] or null × 16], "shot": {"angle": a, '
    '"power": 1|2|3}, "after": [...]} (DESIGN.md, "Shot record")'
)


@dataclass(frozen=True)
class ShotRecord:
    """One executed shot. ``before``/``after``: ``(16, 2)`` centres in m, NaN rows for balls
    pocketed or not seen. ``power`` 1–3 or None; ``speed`` the known launch speed (m/s) or None
    (at least one of the two is given)."""

    before: np.ndarray
    angle: float
    power: int | None
    after: np.ndarray
    speed: float | None = None
    source: str = ""  # "file:line" it was read from
    extra: dict = field(default_factory=dict, compare=False)  # the shot's other keys (x, y, …)

    def to_json(self) -> dict:
        shot = dict(self.extra)
        shot["angle"] = self.angle
        if self.power is not None:
            shot["power"] = self.power
        if self.speed is not None:
            shot["speed"] = self.speed
        return {"before": _state_json(self.before), "shot": shot, "after": _state_json(self.after)}


def _state_json(balls: np.ndarray) -> list:
    return [None if np.isnan(b).any() else [float(b[0]), float(b[1])] for b in balls]


def _state(rows, name: str, params: Params) -> np.ndarray:
    if not isinstance(rows, list) or len(rows) != N_BALLS:
        got = f"{len(rows)} entries" if isinstance(rows, list) else type(rows).__name__
        raise ValueError(f'"{name}" must be a list of 16 entries (one per ball), got {got}')
    out = np.full((N_BALLS, 2), np.nan)
    L, W = params.table.length, params.table.width
    for i, row in enumerate(rows):
        if row is None:
            continue
        ok = isinstance(row, list) and len(row) == 2
        ok = ok and all(isinstance(c, int | float) and not isinstance(c, bool) for c in row)
        if not ok or not all(math.isfinite(c) for c in row):
            raise ValueError(f'"{name}" ball {i} must be [x, y] (two finite numbers) or null')
        x, y = float(row[0]), float(row[1])
        if not (-0.01 <= x <= L + 0.01 and -0.01 <= y <= W + 0.01):
            raise ValueError(f'"{name}" ball {i} at ({x:.3f}, {y:.3f}) m is off the table')
        out[i] = x, y
    return out


def parse_record(obj, params: Params | None = None, source: str = "") -> ShotRecord:
    """One decoded JSON line → a :class:`ShotRecord`; ``ValueError`` saying what is wrong."""
    params = params or Params()
    if not isinstance(obj, dict):
        raise ValueError("a record must be a JSON object")
    missing = [k for k in ("before", "shot", "after") if k not in obj]
    if missing:
        raise ValueError(f"missing key(s) {', '.join(missing)}")
    before = _state(obj["before"], "before", params)
    after = _state(obj["after"], "after", params)
    if np.isnan(before[0]).any():
        raise ValueError("no cue ball (ball 0) in the before state")
    shot = obj["shot"]
    if not isinstance(shot, dict):
        raise ValueError('"shot" must be an object {"angle": a, "power": p}')
    angle = shot.get("angle")
    if not isinstance(angle, int | float) or isinstance(angle, bool) or not math.isfinite(angle):
        raise ValueError('"shot" needs a finite "angle" in radians')
    power, speed = shot.get("power"), shot.get("speed")
    if power is None and speed is None:
        raise ValueError('"shot" needs a "power" (1, 2 or 3) or a known launch "speed" (m/s)')
    if power is not None and power not in (1, 2, 3):
        raise ValueError(f'"power" must be 1, 2 or 3, not {power!r}')
    if speed is not None and (
        not isinstance(speed, int | float) or isinstance(speed, bool) or not 0 < speed < 20
    ):
        raise ValueError(f'"speed" must be a launch speed in m/s (0–20), not {speed!r}')
    extra = {k: v for k, v in shot.items() if k not in ("angle", "power", "speed")}
    return ShotRecord(
        before=before, angle=float(angle) % (2 * math.pi),
        power=None if power is None else int(power), after=after,
        speed=None if speed is None else float(speed), source=source, extra=extra,
    )  # fmt: skip


def read_records(
    paths, params: Params | None = None
) -> tuple[list[ShotRecord], list[str]]:
    """Every valid record of the JSONL files ``paths``, and one problem line per bad line
    (``file:line: what (hint)``). A missing or unreadable file raises :class:`BadInput`."""
    params = params or Params()
    records: list[ShotRecord] = []
    problems: list[str] = []
    for path in paths:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise BadInput(
                f"shot records file {p} not found", hint="give the run's shots.jsonl files"
            ) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise BadInput(f"cannot read {p}: {exc}", hint="a UTF-8 JSON Lines file") from None
        for n, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            where = f"{p}:{n}"
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as exc:
                problems.append(f"{where}: not JSON ({exc.msg}, column {exc.colno}); hint: "
                                f"{FORMAT_HINT}")  # fmt: skip
                continue
            try:
                records.append(parse_record(obj, params, where))
            except ValueError as exc:
                problems.append(f"{where}: {exc}; hint: {FORMAT_HINT}")
    return records, problems


def record_json(before, shot: dict, after, **extra) -> dict:
    """The record object of one shot: ``before``/``after`` ``(16, 2)`` (NaN rows absent),
    ``shot`` the shot sent (``angle``, ``power`` or ``speed``, optionally ``x``, ``y``);
    ``extra`` keys (time, run, photo names) are added at the top level."""
    out = {
        "before": _state_json(np.asarray(before, float)),
        "shot": {k: (float(v) if isinstance(v, np.floating) else v) for k, v in shot.items()},
        "after": _state_json(np.asarray(after, float)),
    }
    out.update(extra)
    return out


def append_record(path: str | os.PathLike, record: dict) -> None:
    """Append one record (a :func:`record_json` dict) as one line to ``path`` (made if new)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    line = json.dumps(record, separators=(",", ":"), allow_nan=False)
    with p.open("a", encoding="utf-8") as f:
        f.write(line + "\n")


def _moved(before: np.ndarray, after: np.ndarray, tol: float = MOVE_TOL) -> np.ndarray:
    """(16,) True for balls present before that are gone after or displaced more than ``tol``."""
    present = ~np.isnan(before[:, 0])
    gone = present & np.isnan(after[:, 0])
    shift = np.linalg.norm(np.nan_to_num(after - before), axis=1)
    return gone | (present & ~gone & (shift > tol))


def is_rack(balls: np.ndarray, params: Params) -> bool:
    """True when at least ``RACK_MIN_BALLS`` object balls sit in one tight cluster (a rack)."""
    obj = balls[1:][~np.isnan(balls[1:, 0])]
    if len(obj) < RACK_MIN_BALLS:
        return False
    d = np.linalg.norm(obj[:, None] - obj[None], axis=-1) + np.eye(len(obj)) * 1e9
    tight = d.min(axis=1) <= 2 * params.ball.radius + RACK_GAP
    if tight.sum() < RACK_MIN_BALLS:
        return False
    centre = np.median(obj[tight], axis=0)
    return int((np.linalg.norm(obj[tight] - centre, axis=1) < 6 * params.ball.radius).sum()) >= (
        RACK_MIN_BALLS
    )


def outcome_problem(record: ShotRecord, params: Params | None = None) -> str | None:
    """Why ``record``'s after state cannot be the outcome of its shot, or None when it can.

    Checks, in order: a ball absent before and present after (it reappeared: put back by hand,
    or a new rack); a rack set up again; the cue ball did not move; a ball moved more than
    ``MOVE_TOL`` that none of the shots near the one sent moves (one batch of
    ``len(FAN_ANGLE_DEG) × len(FAN_SPEEDS)`` shots through :func:`physics.simulate`)."""
    from physics import simulate

    params = params or Params()
    before, after = record.before, record.after
    back = np.isnan(before[:, 0]) & ~np.isnan(after[:, 0])
    if back.any():
        ids = ", ".join(str(i) for i in np.flatnonzero(back))
        return f"ball(s) {ids} reappeared after being pocketed (put back by hand, or a new rack)"
    if is_rack(after, params) and not is_rack(before, params):
        return "the after state is a fresh rack (the table was reset)"
    moved = _moved(before, after)
    if not moved[0]:
        return "the cue ball did not move (the shot was not executed, or the photo is the old one)"
    speed = record.speed if record.speed is not None else params.power_speed(record.power)
    da = np.radians(np.array(FAN_ANGLE_DEG))
    angles = np.repeat(record.angle + da, len(FAN_SPEEDS))
    speeds = np.tile(speed * np.array(FAN_SPEEDS), len(FAN_ANGLE_DEG))
    out = simulate(before, angles, speeds, params)
    reach = np.zeros(N_BALLS, bool)
    for final in out.final:
        reach |= _moved(before, final, tol=1e-6)
    stray = moved & ~reach
    stray[0] = False
    if stray.any():
        i = int(np.flatnonzero(stray)[0])
        what = ("was pocketed" if np.isnan(after[i, 0]) else
                f"moved {100 * np.linalg.norm(after[i] - before[i]):.1f} cm")  # fmt: skip
        return (f"ball {i} {what}, but no shot near this one (aim ±{max(FAN_ANGLE_DEG)}°, speed "
                f"×{min(FAN_SPEEDS)}–{max(FAN_SPEEDS)}) touches it: moved by hand?")  # fmt: skip
    return None
