"""The µC bridge: the PC end of the serial link (DESIGN.md, seed §9.1) over pyserial.

One reader thread owns the port's input and hands every byte to the PC end of the firmware's
own link, :class:`firmware.link.PcLink` (one codec and one set of link rules for both ends).
The link
- speaks the seed's protocol v1 until the board announces v2 (length, sequence number and
  CRC-16 in every frame), and then v2 (``firmware/link.py`` says how neither end is stranded);
- receipts every shot request itself, and makes one request of all those within
  ``REQUEST_COOLDOWN`` of the last accepted one (the board's resend after a lost receipt, or a
  flood of 55s from a noisy line): ``on_request`` is called once per accepted request; v1
  receipts go out at most once per half receipt timeout (a real resend comes only after a
  whole one);
- hands the bridge only the receipt of the shot in flight (in v2: the one with its sequence
  number), and the board's error reports;
- counts garbage; while 32 or more bytes of noise came in the last 10 s the status carries a
  ``noisy link`` warning, and the bridge publishes a ``link`` event when that starts and ends
  (never one per byte: a noisy line gives a bounded number of events).

:meth:`MicroBridge.send_shot` sends the shot and waits ``serial.receipt_timeout`` for its
receipt, resending the same frame (in v2 the same sequence number, so the board strikes once)
up to ``serial.attempts`` times (:func:`app.robot.retry.until_answered`), then raises its
:class:`~app.robot.retry.LinkTimeout`. A board that stays silent so is not a lost connection:
the status then reads ``connected: true`` with ``silent: true`` and ``error`` saying so, until
the board is heard again.

:meth:`MicroBridge.stop` is the emergency stop over the link: the v2 ``stop`` frame is written
at once by the caller's thread (never behind a shot waiting for its receipt: the link and the
port are held only for the write of one frame), and the reader resends it every
``serial.receipt_timeout`` until the board receipts it, ``serial.attempts`` sends in all; then a
``link`` event says that the board did not confirm it (a seed board has no stop over the link:
its own stop button is the only one).

The port is any pyserial URL (a device, ``socket://host:port``, a pseudo-terminal), opened by
``opener`` (``serial.serial_for_url``; tests give a fake port). If it fails (a board
unplugged), the reader reports the link down and reopens it every ``REOPEN_PERIOD``; each
opening starts the version negotiation afresh.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import serial

from app.robot.retry import LinkTimeout, NoAnswer, until_answered
from firmware import protocol
from firmware.link import PcLink
from physics.params import Params

if TYPE_CHECKING:  # the hub's type only: the robot's parts do not import the server
    from app.server.events import EventHub

READ_TIMEOUT = 0.05  # s, how long one read blocks: bounds how fast the reader notices close()
REOPEN_PERIOD = 1.0  # s, between attempts to reopen a failed port
REQUEST_COOLDOWN = 1.0  # s: shot requests within this of the last accepted one are one request
NOISY_BYTES = 32  # bytes of noise within NOISY_WINDOW that make the link "noisy"
NOISY_WINDOW = 10.0  # s


def _now_us() -> int:
    return int(time.monotonic() * 1e6)


class MicroBridge:
    def __init__(
        self,
        url: str,
        hub: EventHub,
        params: Params,
        on_request: Callable[[], None] = lambda: None,
        opener: Callable[..., serial.SerialBase] = serial.serial_for_url,
        protocol_version: int = 2,
    ):
        self.url = url
        self.hub = hub
        self.params = params
        self.on_request = on_request
        self._opener = opener
        self._port: serial.SerialBase | None = None
        s = params.serial
        self.link = PcLink(
            self._write,
            v2=protocol_version >= 2,
            request_cooldown_us=int(REQUEST_COOLDOWN * 1e6),
            receipt_interval_us=int(s.receipt_timeout * 1e6 / 2),
            noisy_bytes=NOISY_BYTES,
            noisy_window_us=int(NOISY_WINDOW * 1e6),
        )
        self._link_lock = threading.RLock()  # the link's state: reader and sender threads
        self._write_lock = threading.Lock()
        self._receipt = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.connected = False
        self.error: str | None = None
        self.silent = False  # the board let a shot time out and has not been heard since
        self.noisy = False
        self.last_seen: float | None = None
        self._heard_us: int | None = None
        self._version = 1
        self.requests = 0
        self.receipts = 0
        self.shots_sent = 0
        self.stops_sent = 0
        self.stop_state: str | None = None  # None, "sent", "receipted" or "unconfirmed"
        self._stop_resend_at: float | None = None  # monotonic s of the next resend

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

    @property
    def garbage(self) -> int:
        """Bytes from the board dropped so far (noise, unexpected bytes, bad frames)."""
        return self.link.garbage

    def warning(self, now_us: int | None = None) -> str | None:
        """The noisy-link warning, or None on a quiet link."""
        now = _now_us() if now_us is None else now_us
        with self._link_lock:
            if not self.link.noisy(now):
                return None
            noise = self.link.recent_noise(now)
        return (
            f"noisy link: {noise} bytes of noise from the board in the last {NOISY_WINDOW:g} s "
            f"({self.link.garbage} garbage bytes in all); check the cable, the Bluetooth/Wi-Fi "
            "signal and the baud rate"
        )

    def status(self) -> dict:
        now = _now_us()
        with self._link_lock:
            link = self.link.status(now)
        return {
            "url": self.url,
            "connected": self.connected,
            "error": self.error,
            "silent": self.silent,
            "noisy": link["noisy"],
            "warning": self.warning(now),
            "protocol": link["protocol"],
            "garbage": link["garbage"],
            "last_seen": self.last_seen,
            "requests": self.requests,
            "receipts": self.receipts,
            "shots_sent": self.shots_sent,
            "stop": self.stop_state,
            "link": link,
        }

    # -- sending ----------------------------------------------------------------------------
    def send_shot(self, x: float, y: float, angle: float, power: int,
                  on_sent: Callable[[int], None] | None = None) -> int:
        """Send one shot until the µC receipts it; returns the attempts it took.
        ``on_sent(attempt)`` is called as each frame has been written."""
        s = self.params.serial
        sent = []  # the link's Outgoing of this shot, once sent

        def attempt(n: int) -> None:
            self._receipt.clear()
            with self._link_lock:
                if sent:
                    self.link.send(sent[0])
                else:
                    sent.append(self.link.send_shot(x, y, angle, power))
                version = sent[0].version
            self.shots_sent += 1
            self.hub.publish("mcu", message="shot", attempt=n, protocol=version,
                             shot={"x": x, "y": y, "angle": angle, "power": power})
            if on_sent is not None:
                on_sent(n)
            if not self._receipt.wait(s.receipt_timeout):
                raise NoAnswer(f"no receipt within {s.receipt_timeout:g} s")

        try:
            _, attempts = until_answered(
                self.hub, "mcu", s.attempts, attempt,
                detail=f"the µC did not receipt the shot after {s.attempts} attempts "
                f"({s.receipt_timeout:g} s each)",
                hint=f"check the serial link ({self.url}): cable or Bluetooth/Wi-Fi pairing, "
                "power of the board, baud rate; then press take-shot again",
            )
        except LinkTimeout:
            with self._link_lock:
                self.link.give_up(sent[0] if sent else None)
                self.link.pending = None
            if self.connected:  # the port is fine: the board is what went quiet
                self._set_silent(True, s.attempts)
            raise
        return attempts

    def stop(self) -> dict:
        """The emergency stop: the stop frame goes out now (resent by the reader until
        receipted); returns what was done, for the caller to show."""
        if not self.link.v2:
            return {"sent": False, "protocol": 1, "detail": "this server speaks the seed protocol "
                    "only, which has no stop over the link: press the machine's stop button"}
        with self._link_lock:
            out = self.link.send_stop()
            self._stop_resend_at = time.monotonic() + self.params.serial.receipt_timeout
        self.stops_sent += 1
        self.stop_state = "sent"
        sent = self.connected
        self.hub.publish("mcu", message="stop", attempt=1, seq=out.seq)
        detail = ("the stop was sent to the board" if sent else
                  f"the link is down ({self.error}): the stop is resent when it is back")
        return {"sent": sent, "protocol": 2, "detail": detail}

    def _resend_stop(self) -> None:
        """The reader's turn: resend an unreceipted stop, or give up after ``attempts``."""
        if self._stop_resend_at is None:
            return
        s = self.params.serial
        with self._link_lock:
            out = self.link.stop_pending
            if out is None:
                self._stop_resend_at = None
                return
            if out.receipted:
                self._stop_resend_at = None
                receipted, give_up = True, False
            elif time.monotonic() < self._stop_resend_at:
                return
            elif out.attempts >= s.attempts:
                self._stop_resend_at = None
                self.link.stop_pending = None
                receipted, give_up = False, True
            else:
                self.link.send(out)
                self._stop_resend_at = time.monotonic() + s.receipt_timeout
                receipted, give_up, attempt = False, False, out.attempts
        if receipted:
            self.stop_state = "receipted"
            self.hub.publish("mcu", message="stop_receipt", protocol=2)
        elif give_up:
            self.stop_state = "unconfirmed"
            self.hub.publish("link", link="mcu", state="retry", detail=(
                f"the board did not receipt the stop after {s.attempts} sends: it may speak only "
                "the seed protocol, which has no stop over the link; press its stop button"))
        else:
            self.stops_sent += 1
            self.hub.publish("mcu", message="stop", attempt=attempt, seq=out.seq)

    # -- internals --------------------------------------------------------------------------
    def _open(self) -> bool:
        try:
            self._port = self._opener(
                self.url, baudrate=self.params.serial.baudrate, timeout=READ_TIMEOUT
            )
        except (serial.SerialException, ValueError, OSError) as exc:
            self._set_link(False, f"cannot open {self.url}: {exc}")
            return False
        self._set_link(True, None)
        with self._link_lock:
            self.link.reset()  # a new port: announce v2 again, expect v1 until answered
        return True

    def _set_link(self, connected: bool, error: str | None) -> None:
        changed = connected != self.connected or error != self.error
        self.connected, self.error = connected, error
        self.silent = False
        if changed:
            self.hub.publish("link", link="mcu", state="up" if connected else "down",
                             detail=error or self.url)

    def _set_silent(self, silent: bool, attempts: int = 0) -> None:
        if silent == self.silent:
            return
        self.silent = silent
        if silent:
            self.error = (f"board silent: no receipt for the shot after {attempts} attempts; "
                          "the port is open, so the board may be off, reset or busy")
            self.hub.publish("link", link="mcu", state="silent", detail=self.error)
        else:
            self.error = None
            self.hub.publish("link", link="mcu", state="up", detail="the board answers again")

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
            self._receive(data)
            self._resend_stop()

    def _receive(self, data: bytes) -> None:
        now = _now_us()
        with self._link_lock:
            if data or self.link.parser.in_frame:
                messages = self.link.receive(data, now)
            else:
                messages = []
                self.link.tick(now)  # an unanswered probe times out without new bytes too
            noisy = self.link.noisy(now)
            heard = self.link.last_heard_us
            version = self.link.version
        if heard != self._heard_us:
            self._heard_us = heard
            self._set_silent(False)
        if version != self._version:
            self._version = version
            self.hub.publish("link", link="mcu", state="up", protocol=version,
                             detail=f"protocol v{version}")
        if noisy != self.noisy:
            self.noisy = noisy
            self.hub.publish("link", link="mcu", state="noisy" if noisy else "quiet",
                             detail=self.warning(now) or "the link is quiet again")
        for message in messages:
            self._handle(message)

    def _handle(self, message) -> None:
        if message.kind == protocol.KIND_REQUEST:
            self.requests += 1
            self.hub.publish("mcu", message="request", protocol=message.version)
            self.on_request()
        elif message.kind == protocol.KIND_RECEIPT:
            self.receipts += 1
            self._receipt.set()
            self.hub.publish("mcu", message="receipt", protocol=message.version)
        elif message.kind == protocol.KIND_ERROR:
            self.hub.publish("mcu", message="error", code=message.code)
