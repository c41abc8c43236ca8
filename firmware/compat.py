"""What the firmware needs from the language that CPython and MicroPython spell differently.

The firmware modules run unchanged on MicroPython 1.27 and on CPython. They import ``const``
from here: MicroPython's own (a compile-time constant) when present, otherwise an identity
function. No module of the firmware logic imports ``machine``; only ``firmware/main.py`` does.
"""

try:
    from micropython import const  # noqa: F401  (MicroPython)
except ImportError:  # CPython

    def const(value):
        """The value itself: CPython has no compile-time constants."""
        return value
