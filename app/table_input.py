"""A table state from what a user gives: a photo, JSON, or the 16-line table-state file.

The one home of these input rules, for ``poolbot plan``, ``poolbot detect`` and the server
(``POST /api/plan`` and every photo of the pipeline):
- a *photo* is a file whose name ends in an image suffix, or bytes that start like a JPEG, PNG,
  BMP or WebP; it is decoded with the camera's pixel limit (``camera.max_image_pixels``) and goes
  through ``vision.detect``;
- *JSON* is ``[[x, y] or null × 16]`` or an object ``{"balls": [...], ...}``;
- anything else is the table-state file (``physics.table_state``).
Every failure is a :class:`BadInput` with a hint, never a traceback.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from physics import table_state
from physics.errors import BadInput
from physics.params import Params

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"}
IMAGE_MAGIC = (b"\xff\xd8\xff", b"\x89PNG", b"BM", b"RIFF")
JSON_HINT = 'give [[x, y] or null × 16] or {"balls": [...]}'
FILE_HINT = "give a photo or a table-state file"


def is_photo(data: bytes, name: str = "") -> bool:
    """Whether ``data`` (from a file called ``name``) is to be read as a photo."""
    return Path(name).suffix.lower() in IMAGE_SUFFIXES or bytes(data[:4]).startswith(IMAGE_MAGIC)


def parse_json(raw: bytes, what: str = "the input", hint: str = JSON_HINT,
               code: str = "invalid_table_state"):
    """UTF-8 JSON bytes → the object; :class:`BadInput` (``code``) if not JSON, nested too
    deep or holding a number too long to read."""
    try:
        return json.loads(raw.decode("utf-8") if isinstance(raw, bytes | bytearray) else raw)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:  # JSONDecodeError included
        raise BadInput(f"{what} is not valid JSON: {exc}", hint=hint, code=code) from None


def balls_from_json(obj, params: Params) -> np.ndarray:
    """``[[x, y] or null × 16]`` or ``{"balls": [...]}`` → validated ``(16, 2)`` table state."""
    rows = obj.get("balls") if isinstance(obj, dict) else obj
    return table_state.from_json(rows, params)


def decode_photo(data: bytes, params: Params) -> np.ndarray:
    """Encoded photo → BGR image; :class:`BadInput` for bytes that are not an image."""
    import vision

    return vision.decode_image(data, params.camera.max_image_pixels)


def detect(image: np.ndarray, params: Params, calibration=None, archetypes=None):
    """Image → ``vision.Detection`` (its ``balls`` a validated table state)."""
    import vision

    return vision.detect(image, params, calibration, archetypes)


def read_bytes(path: str | Path, hint: str = FILE_HINT) -> bytes:
    """The bytes of a file the user named; :class:`BadInput` if it cannot be read."""
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise BadInput(f"{path} not found", hint=hint) from None
    except OSError as exc:
        raise BadInput(f"cannot read {path}: {exc.strerror}", hint=hint) from None


def read_photo(path: str | Path, params: Params) -> np.ndarray:
    """The photo in the file at ``path``, decoded."""
    return decode_photo(read_bytes(path, hint="give an existing photo"), params)


def read_file(path: str | Path, params: Params) -> tuple[np.ndarray, list[str]]:
    """The table state in a photo, JSON or table-state file → ``((16, 2), vision warnings)``."""
    path = Path(path)
    data = read_bytes(path)
    if is_photo(data, path.name):
        found = detect(decode_photo(data, params), params)
        return np.asarray(found.balls, float), list(found.warnings)
    if path.suffix.lower() == ".json":
        return balls_from_json(parse_json(data, str(path)), params), []
    return table_state.read(path, params), []
