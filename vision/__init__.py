"""Photo → table state, and the synthetic camera.

Public API: :func:`detect` (photo → :class:`Detection`), :func:`decode_image` (uploaded bytes →
image), :func:`render` (table state → photo), :func:`draw` (annotated photo),
:func:`calibrate_archetypes` (ball colours from a photo of a known layout). The stages live in
``table`` (find the table), ``balls`` (find and fit balls), ``identify``, ``pipeline`` (the whole
stage), ``synthetic`` (the renderer), ``table_sizes`` (7, 8, 9 ft presets); ``real_labels``
and ``bench_real`` are the labelled real photos and their benchmark. OpenCV is imported on
first use, so ``import vision`` stays cheap.
"""

from __future__ import annotations

import importlib

_HOME = {
    "detect": "vision.pipeline",
    "decode_image": "vision.pipeline",
    "draw": "vision.pipeline",
    "Detection": "vision.pipeline",
    "render": "vision.synthetic",
    "render_scene": "vision.synthetic",
    "calibrate_archetypes": "vision.identify",
}


def __getattr__(name):
    if name in _HOME:
        return getattr(importlib.import_module(_HOME[name]), name)
    raise AttributeError(f"module 'vision' has no attribute {name!r}")


__all__ = list(_HOME)
