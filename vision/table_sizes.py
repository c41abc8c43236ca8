"""Table size presets: the playing areas (between the cushion noses) of the common tables.

The vision stage maps a photo through the configured table size (``table.length`` ×
``table.width``, and ``ball.radius``): a photo of another size of table is read at the wrong
scale, and its balls are looked for at the wrong size. :func:`with_preset` puts a preset in a
:class:`physics.params.Params`; :func:`vision.table.aspect_warnings` warns when the table in a
photo is not the configured one's shape.

Playing areas: the WPA's 7, 8 and 9 ft tables (39 × 78, 44 × 88, 50 × 100 in), with 2¼-inch
balls. Bar boxes sold as "7 ft" differ by an inch or two; measure yours and set
``table.length``/``width`` where the aspect warning says so.
"""

from __future__ import annotations

from physics.errors import BadInput

INCH = 0.0254

# name: (length, width, ball radius), m
PRESETS: dict[str, tuple[float, float, float]] = {
    "7ft": (78 * INCH, 39 * INCH, 0.0286),  # 1.981 × 0.991
    "8ft": (88 * INCH, 44 * INCH, 0.0286),  # 2.235 × 1.118 (a "pro 8" is 92 × 46 in)
    "9ft": (100 * INCH, 50 * INCH, 0.0286),  # 2.540 × 1.270, the tournament table
}


def with_preset(params, name: str):
    """``params`` with the preset table ``name`` (``7ft``, ``8ft``, ``9ft``)."""
    key = str(name).strip().lower().replace(" ", "")
    if key not in PRESETS:
        raise BadInput(f"unknown table size preset {name!r}",
                       hint=f"use one of {', '.join(PRESETS)}, or set table.length and "
                       "table.width (m) to your table's playing area")
    length, width, radius = PRESETS[key]
    return params.with_values({"table": {"length": length, "width": width},
                               "ball": {"radius": radius}})
