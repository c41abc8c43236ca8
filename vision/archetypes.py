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
    1: [167.8, 131.5, 194.5],
    2: [55.1, 155.0, 75.5],
    3: [92.5, 182.8, 166.5],
    4: [58.2, 164.8, 89.5],
    5: [133.2, 169.8, 184.0],
    6: [91.8, 92.8, 148.0],
    7: [58.5, 163.5, 146.0],
    8: [10.0, 129.0, 126.5],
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
