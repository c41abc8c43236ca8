"""Plain-JSON conversion for everything the server sends or stores.

Browsers' ``JSON.parse`` rejects ``NaN``; numpy values are not JSON. :func:`plain` turns numpy
arrays and scalars into lists and numbers and every non-finite float into ``null``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """A copy of ``value`` made of dict/list/str/int/float/bool/None only."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, str | int | bool):
        return value
    if hasattr(value, "to_json"):
        return plain(value.to_json())
    return str(value)


def plain_response_class():
    """The server's default response: JSON made by :func:`plain`, so a route's answer holding
    NaN (a pocketed ball's centre) or numpy values is ``null`` and numbers, never a 500."""
    import json

    from fastapi.responses import JSONResponse

    class PlainJSONResponse(JSONResponse):
        def render(self, content: Any) -> bytes:
            return json.dumps(plain(content), ensure_ascii=False, allow_nan=False,
                              separators=(",", ":")).encode("utf-8")

    return PlainJSONResponse
