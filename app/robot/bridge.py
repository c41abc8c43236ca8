"""The µC bridge: the PC end of the byte protocol (DESIGN.md, seed §9.1) over pyserial.

One reader thread owns the port's input. It parses bytes with the firmware's own incremental
``Parser`` (one codec for both ends) and
- answers every shot request (55) with a receipt (200) at once, then calls ``on_request``;
- hands every receipt (200) to a shot being sent.
:meth:`MicroBridge.send_shot` writes the 26-byte shot frame and waits ``serial.receipt_timeout``
for the receipt, resending up to ``serial.attempts`` times (:func:`app.robot.retry.until_answered`),
then raises its :class:`~app.robot.retry.LinkTimeout`. Bytes the parser does not expect are
dropped by it; the bridge counts them for the link status.

The port is any pyserial URL (a device, ``socket://host:port``, a pseudo-terminal). If it fails
(a board unplugged), the reader reports the link down and reopens it every ``REOPEN_PERIOD``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import serial

from app.robot.retry import NoAnswer, until_answered
from firmware import protocol
from physics.params import Params

if TYPE_CHECKING:  # the hub's type only: the robot's parts do not import the server
    from app.server.events import EventHub

READ_TIMEOUT = 0.05  # s, how long one read blocks: bounds how fast the reader notices close()
REOPEN_PERIOD = 1.0  # s, between attempts to reopen a failed port


class MicroBridge:
    def __init__(
        self,
        url: str,
        hub: EventHub,
        params: Params,
        on_request: Callable[[], None] = lambda: None,
    ):
        self.url = url
        self.hub = hub
        self.params = params
        self.on_request = on_request
        self._port: serial.SerialBase | None = None
        self._parser = protocol.Parser(accept=protocol.FROM_MCU)
        self._write_lock = threading.Lock()
        self._receipt = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.connected = False
        self.error: str | None = None
        self.last_seen: float | None = None
        self.requests = 0
        self.receipts = 0
        self.shots_sent = 0

    # -- life cycle -----------------------------------------------------------------------
    def start(self) -> None:
        self._open()
        self._thread = threading.Thread(target=self._read_loop, name="mcu-bridge", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        if self._port is not None:
            self._port.close()

    def status(self) -> dict:
        return {
            "url": self.url,
            "connected": self.connected,
            "error": self.error,
            "last_seen": self.last_seen,
            "requests": self.requests,
            "receipts": self.receipts,
            "shots_sent": self.shots_sent,
        }

    # -- sending ----------------------------------------------------------------------------
    def send_shot(self, x: float, y: float, angle: float, power: int,
                  on_sent: Callable[[int], None] | None = None) -> int:
        """Send one shot frame until the µC receipts it; returns the attempts it took.
        ``on_sent(attempt)`` is called as each frame has been written."""
        frame = protocol.encode_shot(x, y, angle, power)
        s = self.params.serial

        def attempt(n: int) -> None:
            self._receipt.clear()
            self._write(frame)
            self.shots_sent += 1
            self.hub.publish("mcu", message="shot", attempt=n,
                             shot={"x": x, "y": y, "angle": angle, "power": power})
            if on_sent is not None:
                on_sent(n)
            if not self._receipt.wait(s.receipt_timeout):
                raise NoAnswer(f"no receipt within {s.receipt_timeout:g} s")

        _, attempts = until_answered(
            self.hub, "mcu", s.attempts, attempt,
            detail=f"the µC did not receipt the shot after {s.attempts} attempts "
            f"({s.receipt_timeout:g} s each)",
            hint=f"check the serial link ({self.url}): cable or Bluetooth/Wi-Fi pairing, "
            "power of the board, baud rate; then press take-shot again",
        )
        return attempts

    # -- internals --------------------------------------------------------------------------
    def _open(self) -> bool:
        try:
            self._port = serial.serial_for_url(
                self.url, baudrate=self.params.serial.baudrate, timeout=READ_TIMEOUT
            )
        except (serial.SerialException, ValueError, OSError) as exc:
            self._set_link(False, f"cannot open {self.url}: {exc}")
            return False
        self._set_link(True, None)
        return True

    def _set_link(self, connected: bool, error: str | None) -> None:
        changed = connected != self.connected or error != self.error
        self.connected, self.error = connected, error
        if changed:
            self.hub.publish("link", link="mcu", state="up" if connected else "down",
                             detail=error or self.url)

    def _write(self, data: bytes) -> None:
        with self._write_lock:
            port = self._port
            if port is None or not self.connected:
                return  # the attempt counts as lost; the reader reopens the port
            try:
                port.write(data)
                port.flush()
            except (serial.SerialException, OSError) as exc:
                self._set_link(False, f"write failed: {exc}")

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            if not self.connected:
                if self._port is not None:
                    self._port.close()
                if self._stop.wait(REOPEN_PERIOD):
                    return
                self._open()
                continue
            try:
                data = self._port.read(max(1, self._port.in_waiting))
            except (serial.SerialException, OSError, TypeError) as exc:
                if self._stop.is_set():
                    return
                self._set_link(False, f"read failed: {exc}")
                continue
            if data:
                self.last_seen = time.time()
                for message in self._parser.feed(data):
                    self._handle(message)

    def _handle(self, message) -> None:
        if message.kind == protocol.KIND_REQUEST:
            self._write(protocol.RECEIPT_BYTES)
            self.requests += 1
            self.hub.publish("mcu", message="request")
            self.on_request()
        elif message.kind == protocol.KIND_RECEIPT:
            self.receipts += 1
            self._receipt.set()
            self.hub.publish("mcu", message="receipt")
