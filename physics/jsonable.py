"""Plain JSON of anything poolbot prints, stores or serves.

Browsers' ``JSON.parse`` and strict JSON reject ``NaN``; numpy values are not JSON.
:func:`plain` turns numpy arrays and scalars into lists and numbers and every non-finite float
(an absent ball's centre, a share of nothing) into ``null``. The server's responses
(``app.server.jsonable``), the CLI's and the benchmarks' ``--json`` all use it.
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
