"""The hardware abstraction: the small interfaces the µC program is given in its constructors.

The logic never imports ``machine``. It talks to objects with these methods (MicroPython's own
``machine.Pin`` and ``machine.UART`` already have them; ``firmware.sim`` and ``firmware.host``
provide host versions):

- **pin**: ``value()`` reads 0/1, ``value(v)`` drives an output.
- **uart**: ``any()`` bytes waiting, ``read(n)`` up to n bytes (or None), ``write(data)``.
- **clock**: ``now_us()`` monotonic integer microseconds, ``sleep_until_us(t)``,
  ``sleep_us(d)``.
- **events**: a callable ``emit(kind, data)`` receiving each machine event (a name and a dict);
  on a board it may print to the console or do nothing.

``TicksClock`` is the board clock: MicroPython's wrapping ``time.ticks_us`` unwrapped into a
monotonic count, with ``time.sleep_us`` for waits.
"""

import time

if hasattr(time, "ticks_us"):  # MicroPython
    _ticks_us = time.ticks_us
    _ticks_diff = time.ticks_diff
    _sleep_us = time.sleep_us
else:  # CPython, so that main.build can be checked on a PC

    def _ticks_us():
        return time.monotonic_ns() // 1000

    def _ticks_diff(a, b):
        return a - b

    def _sleep_us(us):
        time.sleep(us / 1000000)


class TicksClock:
    """A monotonic µs clock from ``time.ticks_us`` (MicroPython), unwrapped across wraps."""

    def __init__(self):
        self._last = _ticks_us()
        self._now = 0

    def now_us(self) -> int:
        tick = _ticks_us()
        self._now += _ticks_diff(tick, self._last)
        self._last = tick
        return self._now

    def sleep_us(self, us: int) -> None:
        if us > 0:
            _sleep_us(us)

    def sleep_until_us(self, t_us: int) -> None:
        self.sleep_us(t_us - self.now_us())


def no_events(kind, data):
    """An ``emit`` that drops every event."""
