"""The µC communicator (seed §5.4.4): the µC's end of the byte protocol.

- ``request()`` sends the shot request 55 and waits for the receipt 200; without it within the
  receipt timeout it sends 55 again, up to ``attempts`` sends in all, then reports ``gave_up``.
- Every shot frame that arrives is answered with 200 at once, whatever the controller then does
  with it (execute, or ignore after cancel): the PC must never resend a shot the µC has seen.
- A 200 that answers nothing and any byte the µC does not expect are ignored.

``service(now_us)`` is called from the controller's loop; it reads the UART, acts, and returns
what happened: a list of ``("receipt", None)``, ``("shot", Shot)``, ``("gave_up", attempts)``.
"""

from firmware import protocol


class Communicator:
    def __init__(self, uart, config, emit):
        self.uart = uart
        self.config = config
        self.emit = emit
        self.parser = protocol.Parser(protocol.FROM_PC, config.frame_timeout_us)
        self.waiting_receipt = False
        self.attempts = 0
        self._deadline = 0

    def _send(self, data, name):
        self.uart.write(data)
        self.emit("sent", {"message": name})

    def request(self, now_us: int) -> None:
        """Send 55 and start waiting for its receipt."""
        self.waiting_receipt = True
        self.attempts = 1
        self._deadline = now_us + self.config.receipt_timeout_us
        self._send(protocol.REQUEST_BYTES, protocol.KIND_REQUEST)

    def stop_waiting(self) -> None:
        self.waiting_receipt = False

    def service(self, now_us: int) -> list:
        out = []
        waiting = self.uart.any()
        if waiting:
            data = self.uart.read(waiting)
            if data:
                for message in self.parser.feed(data, now_us):
                    self._on_message(message, out)
        if self.waiting_receipt and now_us >= self._deadline:
            if self.attempts >= self.config.attempts:
                self.waiting_receipt = False
                out.append(("gave_up", self.attempts))
            else:
                self.attempts += 1
                self._deadline = now_us + self.config.receipt_timeout_us
                self._send(protocol.REQUEST_BYTES, protocol.KIND_REQUEST)
        return out

    def _on_message(self, message, out):
        if message.kind == protocol.KIND_SHOT:
            self._send(protocol.RECEIPT_BYTES, protocol.KIND_RECEIPT)
            self.emit(
                "received",
                {
                    "message": "shot",
                    "x": message.x,
                    "y": message.y,
                    "angle": message.angle,
                    "power": message.power,
                },
            )
            out.append(("shot", message))
        elif message.kind == protocol.KIND_RECEIPT:
            if self.waiting_receipt:
                self.waiting_receipt = False
                self.emit("received", {"message": "receipt"})
                out.append(("receipt", None))
            else:
                self.emit("received", {"message": "receipt", "ignored": True})
