"""The µC communicator (seed §5.4.4): the µC's end of the byte protocol, on a ``link.Link``.

- ``start()`` announces protocol v2 (a hello) when the config's ``protocol`` is 2; the link
  speaks the seed's v1 until the PC has announced v2 too (``firmware.link``).
- ``request()`` sends the shot request and waits for its receipt; without it within the
  receipt timeout it sends the request again, up to ``attempts`` sends in all, then reports
  ``gave_up`` (and the link forgets a v2 negotiation, so the next request starts from v1).
- Every shot that arrives is answered with a receipt at once, whatever the controller then does
  with it (execute, or ignore after cancel): the PC must never resend a shot the µC has seen. A
  v2 shot resent with the same sequence number is receipted again by the link and not handed
  to the controller a second time.
- A receipt that answers nothing (v2: one carrying another sequence number) and any byte the µC
  does not expect are ignored; the bytes dropped are counted (``garbage``) and reported in a
  ``link`` event at most once per ``NOISE_REPORT_US``.
- ``report_error(code)`` tells the PC about an error (v2 only; v1 has no such message).

``service(now_us)`` is called from the controller's loop; it reads the UART, acts, and returns
what happened: a list of ``("receipt", None)``, ``("shot", Shot)``, ``("gave_up", attempts)``,
``("stop", None)`` (the PC's emergency stop, receipted at once; a resent stop is receipted
again by the link and not handed on twice).
"""

from firmware import protocol
from firmware.link import ROLE_MCU, Link

NOISE_REPORT_US = 1000000  # at most one garbage report a second


class Communicator:
    def __init__(self, uart, config, emit):
        self.uart = uart
        self.config = config
        self.emit = emit
        self.link = Link(ROLE_MCU, uart.write, config.protocol >= 2, config.frame_timeout_us)
        self.parser = self.link.parser
        self.waiting_receipt = False
        self.attempts = 0
        self._pending = None
        self._deadline = 0
        self._version = 1
        self._duplicates = 0
        self._garbage_reported = 0
        self._next_noise_report_us = 0

    @property
    def garbage(self) -> int:
        """Bytes from the PC dropped so far (noise, unexpected bytes, bad frames)."""
        return self.link.garbage

    def start(self) -> None:
        """Power-on: announce protocol v2 if the config speaks it."""
        self.link.start()

    def _send(self, name):
        self.link.send(self._pending)
        self.emit("sent", {"message": name, "protocol": self._pending.version})

    def request(self, now_us: int) -> None:
        """Send the shot request and start waiting for its receipt."""
        self.waiting_receipt = True
        self.attempts = 1
        self._deadline = now_us + self.config.receipt_timeout_us
        self._pending = self.link.request()
        self.emit("sent", {"message": protocol.KIND_REQUEST, "protocol": self._pending.version})

    def stop_waiting(self) -> None:
        self.waiting_receipt = False

    def report_error(self, code) -> None:
        if self.link.report_error(code):
            self.emit("sent", {"message": "error", "code": code, "protocol": 2})

    def service(self, now_us: int) -> list:
        out = []
        waiting = self.uart.any()
        data = self.uart.read(waiting) if waiting else None
        if data or self.parser.in_frame:
            for message in self.link.receive(data or b"", now_us):
                self._on_message(message, out)
            self._report_link(now_us)
        if self.waiting_receipt and now_us >= self._deadline:
            if self.attempts >= self.config.attempts:
                self.waiting_receipt = False
                self.link.give_up(self._pending)
                out.append(("gave_up", self.attempts))
            else:
                self.attempts += 1
                self._deadline = now_us + self.config.receipt_timeout_us
                self._send(protocol.KIND_REQUEST)
        return out

    def _report_link(self, now_us):
        if self.link.version != self._version:
            self._version = self.link.version
            self.emit("link", {"protocol": self._version})
        if self.link.duplicates != self._duplicates:
            self._duplicates = self.link.duplicates
            self.emit("received", {"message": "shot", "duplicate": True})
        garbage = self.link.garbage
        if garbage != self._garbage_reported and now_us >= self._next_noise_report_us:
            self._garbage_reported = garbage
            self._next_noise_report_us = now_us + NOISE_REPORT_US
            self.emit("link", {"garbage": garbage})

    def _on_message(self, message, out):
        if message.kind == protocol.KIND_SHOT:
            self.link.receipt(message)
            self.emit("sent", {"message": protocol.KIND_RECEIPT, "protocol": message.version})
            self.emit(
                "received",
                {
                    "message": "shot",
                    "x": message.x,
                    "y": message.y,
                    "angle": message.angle,
                    "power": message.power,
                    "protocol": message.version,
                },
            )
            out.append(("shot", message))
        elif message.kind == protocol.KIND_STOP:
            self.link.receipt(message)
            self.emit("received", {"message": "stop", "protocol": 2})
            out.append(("stop", None))
        elif message.kind == protocol.KIND_RECEIPT:
            if self.waiting_receipt and self.link.answers(message, self._pending):
                self.waiting_receipt = False
                self.emit("received", {"message": "receipt", "protocol": message.version})
                out.append(("receipt", None))
            else:
                self.emit("received", {"message": "receipt", "ignored": True})
