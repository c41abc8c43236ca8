"""The µC program on a PC: the simulated machine behind a real serial port (CPython only).

- ``HostRobot(port_url)``: the firmware on a ``SimMachine`` in a thread, in real time (or
  ``time_scale`` times faster), talking over any pyserial URL — a device, ``socket://host:port``
  or a pseudo-terminal path. ``press(button)`` presses a button; every machine event goes to
  ``emit(kind, data)``. This is what ``poolbot firmware`` and the virtual robot run.
- ``PtyLink()``: two pseudo-terminals joined back to back by a relay thread, so that *both* ends
  are real tty paths pyserial can open (``paths``: the firmware opens one, the PC bridge the
  other). ``fault(direction, data) -> data`` may drop or garble bytes in flight for tests;
  direction is 0 for bytes written on ``paths[0]``, 1 for ``paths[1]``.
- ``config_from_params(params)``: the firmware config with the reachable ranges, park positions
  and serial timeouts of a loaded ``physics.Params`` (the firmware cannot import physics on a
  board, but on a PC it should honour ``poolbot.toml``).

The real clock sleeps only when the step schedule is at least 1 ms ahead of the wall clock, so
steps come in bursts of at most 1 ms instead of a busy wait per step (what matters on a PC is
the protocol and the events, not µs pulse timing; the fake clock of the tests is exact).
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from collections.abc import Callable

from firmware.config import Config, make_config
from firmware.sim import SimMachine
from firmware.wiring import build_controller

_MIN_SLEEP_US = 1000


class RealClock:
    """Machine time in µs from the monotonic wall clock, ``time_scale`` times as fast."""

    def __init__(self, time_scale: float = 1.0):
        if not time_scale > 0:
            raise ValueError("time_scale must be positive")
        self.time_scale = time_scale
        self._origin = time.monotonic_ns()

    def now_us(self) -> int:
        return int((time.monotonic_ns() - self._origin) * self.time_scale / 1000)

    def sleep_us(self, us: int) -> None:
        self.sleep_until_us(self.now_us() + us)

    def sleep_until_us(self, t_us: int) -> None:
        ahead = t_us - self.now_us()
        if ahead >= _MIN_SLEEP_US:
            time.sleep(ahead / 1e6 / self.time_scale)


class SerialUart:
    """The firmware's UART interface over an open pyserial port (non-blocking reads)."""

    def __init__(self, port):
        self.port = port

    def any(self) -> int:
        return self.port.in_waiting

    def read(self, n: int = -1) -> bytes | None:
        data = self.port.read(n if n and n > 0 else self.port.in_waiting)
        return data or None

    def write(self, data: bytes) -> int:
        return self.port.write(data)


def open_port(url: str, baudrate: int = 115200):
    """A pyserial port for ``url`` (device path, ``socket://``, pty path), non-blocking."""
    import serial

    return serial.serial_for_url(url, baudrate=baudrate, timeout=0, write_timeout=2)


def config_from_params(params, overrides: dict | None = None) -> Config:
    """The firmware config matching ``physics.Params`` (machine ranges, parks, serial)."""
    from physics.geometry import table_geometry

    m, s = table_geometry(params), params.serial  # the machine's limits, derived from the table
    values = {
        "x_range": tuple(m.x_range),
        "y_range": tuple(m.y_range),
        "park_positions": tuple(tuple(p) for p in m.park_positions),
        "receipt_timeout": float(s.receipt_timeout),
        "attempts": int(s.attempts),
    }
    values.update(overrides or {})
    return make_config(values)


class HostRobot:
    """The firmware on a simulated machine, in a thread, over a real serial port."""

    def __init__(
        self,
        port_url: str,
        config: Config | None = None,
        emit: Callable[[str, dict], None] | None = None,
        start_pose: tuple | None = None,
        time_scale: float = 1.0,
        baudrate: int = 115200,
        record_limit: int = 100000,
    ):
        self.port_url = port_url
        self.config = config or make_config()
        self._emit = emit or (lambda kind, data: None)
        self.clock = RealClock(time_scale)
        self.machine = SimMachine(self.config, self.clock, start_pose, record_limit=record_limit)
        self.baudrate = baudrate
        self.port = None
        self.controller = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self.failure: str | None = None

    def start(self) -> HostRobot:
        """Open the port (``OSError``/``serial.SerialException`` if it cannot) and run."""
        self.port = open_port(self.port_url, self.baudrate)
        self.controller = build_controller(
            self.config, self.clock, SerialUart(self.port), self.machine.pins, self._emit
        )
        self._thread = threading.Thread(target=self._run, name="poolbot-firmware", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            self.controller.start()
            while not self._stopping.is_set():
                self.controller.run_once()
        except Exception as exc:  # the link died (port closed, socket reset): say so and end
            if not self._stopping.is_set():
                self.failure = f"{type(exc).__name__}: {exc}"
                self._emit("error", {"code": "link_failed", "detail": self.failure})

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def press(self, button: str) -> None:
        """Press a button (move, shot, cancel, stop, stop1, stop2) for 0.1 s of machine time."""
        self.machine.press(button)

    def stop(self) -> None:
        """Stop the program (a stop button ends any motion at once) and close the port."""
        self._stopping.set()
        if self.running:
            self.machine.press("stop")
            self._thread.join(timeout=5)
        if self.port is not None:
            self.port.close()

    def __enter__(self) -> HostRobot:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class PtyLink:
    """Two pseudo-terminals joined back to back: what one end writes, the other reads."""

    def __init__(self, fault: Callable[[int, bytes], bytes] | None = None):
        self.fault = fault
        self._masters = []
        self._slaves = []
        paths = []
        for _ in range(2):
            master, slave = os.openpty()
            tty.setraw(slave)
            self._masters.append(master)
            self._slaves.append(slave)  # kept open: the master then never reads EOF
            paths.append(os.ttyname(slave))
        self.paths = tuple(paths)
        self._wake_r, self._wake_w = os.pipe()
        self._thread = threading.Thread(target=self._relay, name="poolbot-pty-link", daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        a, b = self._masters
        while True:
            ready, _, _ = select.select([a, b, self._wake_r], [], [])
            if self._wake_r in ready:
                return
            for source in ready:
                try:
                    data = os.read(source, 4096)
                except OSError:
                    continue
                direction = 0 if source == a else 1
                if self.fault is not None:
                    data = self.fault(direction, data)
                if data:
                    os.write(b if source == a else a, data)

    def close(self) -> None:
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=2)
        for fd in self._masters + self._slaves + [self._wake_r, self._wake_w]:
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> PtyLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
