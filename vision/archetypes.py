"""Ball colour archetypes: the median LAB colour (OpenCV 8-bit: L 0-255, a and b offset 128) of
the lit side of each ball colour, white-balanced, as the identification measures it.

Keys 1-8 are the colours of the solids (9-15 share the colour of number - 8): 1 yellow, 2 blue,
3 red, 4 purple, 5 orange, 6 green, 7 maroon, 8 black. These defaults were measured with
:func:`vision.identify.calibrate_archetypes` on the synthetic camera's balls; recalibrate from one
photo of your own balls (``save``/``load`` keep a table as JSON).
"""

from __future__ import annotations

import json
from pathlib import Path

ARCHETYPES: dict[int, list[float]] = {
    1: [177.0, 132.5, 197.5],
    2: [66.5, 151.0, 80.5],
    3: [110.0, 185.0, 165.0],
    4: [72.0, 151.5, 103.5],
    5: [143.0, 172.0, 186.0],
    6: [101.0, 93.0, 148.5],
    7: [55.2, 160.0, 143.5],
    8: [12.0, 128.0, 127.0],
}


def save(table: dict, path: str | Path) -> None:
    Path(path).write_text(json.dumps({str(k): v for k, v in table.items()}, indent=1))


def load(path: str | Path) -> dict[int, list[float]]:
    from physics.errors import BadInput

    try:
        raw = json.loads(Path(path).read_text())
        table = {int(k): [float(x) for x in v] for k, v in raw.items()}
    except (OSError, ValueError, TypeError) as exc:
        raise BadInput(f"archetype file {path} unreadable: {exc}",
                       hint="recalibrate from a photo of a known layout") from None
    if set(table) != set(range(1, 9)) or any(len(v) != 3 for v in table.values()):
        raise BadInput(f"archetype file {path} must hold colours 1-8 as [L, a, b]",
                       hint="recalibrate from a photo of a known layout")
    return table
