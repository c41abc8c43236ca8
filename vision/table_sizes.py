"""Table size presets: the playing areas (between the cushion noses) of the common tables.

The vision stage maps a photo through the configured table size (``table.length`` ×
``table.width``, and ``ball.radius``): a photo of another size of table is read at the wrong
scale, and its balls are looked for at the wrong size. :func:`with_preset` puts a preset in a
:class:`physics.params.Params`; :func:`vision.table.aspect_warnings` warns when the table in a
photo is not the configured one's shape. The presets themselves are ``physics.params``'s
(``table.preset = "9ft"`` in ``poolbot.toml``, or ``POOLBOT_TABLE_PRESET=9ft``).

Playing areas: the WPA's 7, 8 and 9 ft tables (39 × 78, 44 × 88, 50 × 100 in), with 2¼-inch
balls. Bar boxes sold as "7 ft" differ by an inch or two; measure yours and set
``table.length``/``width`` where the aspect warning says so.
"""

from __future__ import annotations

from physics.params import INCH, TABLE_PRESETS, preset_key

PRESETS = TABLE_PRESETS  # name: (length, width, ball radius), m
__all__ = ["INCH", "PRESETS", "with_preset"]


def with_preset(params, name: str):
    """``params`` with the preset table ``name`` (``7ft``, ``8ft``, ``9ft``); the same as the
    parameter ``table.preset``."""
    return params.with_values({"table": {"preset": preset_key(name)}})
