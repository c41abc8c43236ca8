"""The table state a command that takes no photo reads (``simulate``, ``render``).

A table-state file (16 lines ``x, y``) or JSON (``[[x, y] or null × 16]`` / ``{"balls": …}``),
by :mod:`app.table_input`'s rules. A photo is refused with the command that turns it into a
state, and the errors of a state the user wrote carry advice about the file, not the camera
(the camera's troubleshooting hints belong to detected states).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from physics.errors import BadInput

STATE_HINT = (
    "line n of the file is 'x, y' of ball n in metres (table frame: origin at pocket 0, x along "
    "the length, y along the width), 'nan, nan' for a ball not on the table"
)


def read_state(path: str, params, command: str) -> np.ndarray:
    """The validated ``(16, 2)`` state in the file at ``path``; :class:`BadInput` otherwise."""
    from app import table_input
    from physics import table_state

    data = table_input.read_bytes(path, hint="give a table-state file (16 lines 'x, y')")
    if table_input.is_photo(data, Path(path).name):
        raise BadInput(
            f"{path} is a photo; poolbot {command} takes a table state",
            hint=f"turn the photo into one with 'poolbot detect {path} -o state.txt', then "
            f"'poolbot {command} state.txt …'",
            code="invalid_table_state",
        )
    try:
        if Path(path).suffix.lower() == ".json":
            return table_input.balls_from_json(table_input.parse_json(data, path), params)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise BadInput(f"{path} is not a UTF-8 text file", hint=STATE_HINT,
                           code="invalid_table_state") from None
        return table_state.parse(text, params)
    except BadInput as exc:
        raise without_camera_advice(exc) from None


def without_camera_advice(exc: BadInput) -> BadInput:
    """``exc`` with the camera's troubleshooting hints replaced by advice about the file."""
    from physics import table_state

    camera = getattr(table_state, "HINT_VISION", None)
    if camera and camera in exc.hint:
        return BadInput(exc.detail, hint=f"fix the state file: {STATE_HINT}", code=exc.code)
    return exc
