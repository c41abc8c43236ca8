"""The table-state file (seed §9.2): 16 lines ``x, y`` in metres, ``nan, nan`` for an absent ball.

Reading validates the state against the table (DESIGN.md): wrong line count, text that is not two
numbers, a centre off the table or inside a pocket mouth, two balls overlapping by more than
2 mm, no cue ball. Each problem is a :class:`BadInput` naming the line, with a hint about the
state (a detected state adds the camera's troubleshooting hints, seed §8.2.1: ``vision``).
JSON (``[[x, y] or null × 16]``) goes through the same checks. The mouths and pockets are
``physics.geometry``'s.

Decision (DESIGN.md says a resting centre lies in ``[R, L−R] × [R, W−R]``): a ball may also rest
hanging in a pocket's mouth — past the cushion line, between the jaws, in front of the drop line,
touching neither jaw. Real balls stop there, and so do the simulator's; such a state is valid.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from physics.errors import BadInput
from physics.geometry import EDGE_TOLERANCE, table_geometry
from physics.params import Params

N_BALLS = 16
OVERLAP_TOLERANCE = 0.002  # m: two centres closer than 2R - this are "on top of each other"


def parse(text: str, params: Params | None = None) -> np.ndarray:
    """Table-state text → ``(16, 2)`` float array, NaN rows for absent balls; validated."""
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines = lines[:-1]
    if len(lines) != N_BALLS:
        raise BadInput(
            f"table state has {len(lines)} lines, expected exactly 16 (one per ball 0-15)",
            hint="line n holds 'x, y' of ball n, or 'nan, nan' for a ball not on the table",
            code="invalid_table_state",
        )
    balls = np.full((N_BALLS, 2), np.nan)
    for n, line in enumerate(lines):
        parts = [p.strip() for p in line.split(",")]
        try:
            if len(parts) != 2:
                raise ValueError
            x, y = float(parts[0]), float(parts[1])
        except ValueError:
            raise BadInput(
                f"line {n + 1} (ball {n}): {line.strip()[:40]!r} is not two numbers 'x, y'",
                hint="write 'x, y' in metres, or 'nan, nan' for a ball not on the table",
                code="invalid_table_state",
            ) from None
        if math.isnan(x) != math.isnan(y) or math.isinf(x) or math.isinf(y):
            raise BadInput(
                f"line {n + 1} (ball {n}): both coordinates must be numbers, or both nan",
                hint="write 'nan, nan' for a ball not on the table",
                code="invalid_table_state",
            )
        balls[n] = (x, y)
    return validate(balls, params)


def from_json(rows, params: Params | None = None) -> np.ndarray:
    """``[[x, y] or null × 16]`` → ``(16, 2)`` array; validated."""
    if not isinstance(rows, list | tuple) or len(rows) != N_BALLS:
        n = len(rows) if isinstance(rows, list | tuple) else "no"
        raise BadInput(
            f"balls must be a list of 16 entries, got {n}",
            hint="give [x, y] in metres for each ball 0-15, null for a ball not on the table",
            code="invalid_table_state",
        )
    balls = np.full((N_BALLS, 2), np.nan)
    for n, row in enumerate(rows):
        if row is None:
            continue
        try:
            x, y = (float(v) for v in row)
        except (TypeError, ValueError):
            raise BadInput(
                f"ball {n}: {row!r} is not [x, y]",
                hint="give [x, y] in metres, or null for a ball not on the table",
                code="invalid_table_state",
            ) from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise BadInput(
                f"ball {n}: coordinates must be finite numbers",
                hint="use null for a ball not on the table",
                code="invalid_table_state",
            )
        balls[n] = (x, y)
    return validate(balls, params)


def validate(balls: np.ndarray, params: Params | None = None) -> np.ndarray:
    """Check a ``(16, 2)`` state against the table; returns it as float64."""
    params = params or Params()
    balls = np.asarray(balls, dtype=np.float64)
    if balls.shape != (N_BALLS, 2):
        raise BadInput(
            f"table state must hold 16 balls × (x, y), got shape {balls.shape}",
            hint="a table state holds 16 balls (0-15), NaN rows for those not on the table",
            code="invalid_table_state",
        )
    present = ~np.isnan(balls[:, 0])
    if not present.any():
        raise BadInput(
            "no balls on the table", hint="place at least the cue ball", code="invalid_table_state"
        )
    if not present[0]:
        raise BadInput(
            "no cue ball (ball 0) on the table",
            hint="place the cue ball on the table",
            code="invalid_table_state",
        )
    R, L, W = params.ball.radius, params.table.length, params.table.width
    g = table_geometry(params)
    for n in np.flatnonzero(present):
        x, y = balls[n]
        e = EDGE_TOLERANCE
        pocket = g.in_pocket(x, y)
        if pocket >= 0:
            raise BadInput(
                f"ball {n} at ({x:.4f}, {y:.4f}) is behind the drop line of pocket {pocket}",
                hint="a ball there has fallen in: take it out of the state (a ball resting "
                "in the jaws, in front of the drop line, is on the table)",
                code="invalid_table_state",
            )
        if not g.on_cloth(x, y, e) and not g.in_mouth(x, y, e):
            raise BadInput(
                f"ball {n} at ({x:.4f}, {y:.4f}) is off the table "
                f"(centres lie in [{R:.4f}, {L - R:.4f}] × [{R:.4f}, {W - R:.4f}] m, or hang "
                "between the jaws of a pocket)",
                hint="give centres in metres in the table frame (DESIGN.md)",
                code="invalid_table_state",
            )
    idx = np.flatnonzero(present)
    pts = balls[idx]
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    iu = np.triu_indices(len(idx), 1)
    bad = d[iu] < 2 * R - OVERLAP_TOLERANCE
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        a, b = idx[iu[0][k]], idx[iu[1][k]]
        raise BadInput(
            f"balls {a} and {b} overlap by {(2 * R - d[iu][k]) * 1000:.1f} mm "
            f"(centres {d[iu][k] * 1000:.1f} mm apart, a ball is {2 * R * 1000:.1f} mm wide)",
            hint="two balls cannot be on top of each other: check their centres",
            code="invalid_table_state",
        )
    return balls


def in_pocket(x: float, y: float, params: Params) -> int:
    """Pocket number whose throat holds centre (x, y) beyond its drop line, else -1."""
    return table_geometry(params).in_pocket(x, y)


def in_mouth(x: float, y: float, params: Params, tol: float = EDGE_TOLERANCE) -> bool:
    """Whether centre (x, y) rests in a pocket's mouth: between the jaws, touching neither nose
    nor facing (to ``tol``), in front of the drop line."""
    return table_geometry(params).in_mouth(x, y, tol)


def format_state(balls: np.ndarray) -> str:
    """``(16, 2)`` → the 16-line file text (4+ decimals, ``nan, nan`` for absent)."""
    out = []
    for x, y in np.asarray(balls, float):
        out.append("nan, nan" if np.isnan(x) or np.isnan(y) else f"{x:.6f}, {y:.6f}")
    return "\n".join(out) + "\n"


def read(path: str | Path, params: Params | None = None) -> np.ndarray:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BadInput(f"{p} not found", hint="give a table-state file or a photo") from None
    except UnicodeDecodeError:
        raise BadInput(
            f"{p} is not a UTF-8 text table-state file",
            hint="for a photo, use a .jpg/.png name; a state file has 16 lines 'x, y'",
            code="invalid_table_state",
        ) from None
    return parse(text, params)


def write(path: str | Path, balls: np.ndarray) -> None:
    Path(path).write_text(format_state(balls), encoding="utf-8")


def to_json(balls: np.ndarray) -> list:
    return [None if np.isnan(x) else [float(x), float(y)] for x, y in np.asarray(balls, float)]
