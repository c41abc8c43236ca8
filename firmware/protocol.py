"""The µC ↔ PC byte protocol (seed §9.1, DESIGN.md): its one codec, used by both ends.

Wire format (the whole of it)::

    shot request  µC → PC   1 byte   55
    receipt       both ways 1 byte   200
    shot          PC → µC  26 bytes  170, x, y, angle (IEEE-754 float64 little-endian, 8 bytes
                                     each), power (unsigned byte: 1, 2 or 3)

API::

    encode_shot(x, y, angle, power) -> bytes        # the 26-byte shot frame
    REQUEST_BYTES, RECEIPT_BYTES                    # b"\\x37", b"\\xc8"
    p = Parser(accept=FROM_PC)                      # the µC's receiver (FROM_MCU on the PC)
    for message in p.feed(chunk, now_us):           # any chunk of bytes, any split
        message.kind                                # "request" | "receipt" | "shot"
        message.x, .y, .angle, .power               # shots only, exactly as on the wire

How the parser decides (the protocol has no checksum; these are this codec's rules):

- Outside a frame, each byte is looked at alone. A byte in ``accept`` that is ``SHOT_REQUEST`` or
  ``RECEIPT`` is that message; ``SHOT_HEADER`` starts a frame; any other byte is garbage and is
  dropped. A byte the receiver does not expect (not in ``accept``) is garbage too: the µC's
  parser ignores 55, the PC's parser ignores 170 and so never swallows bytes after one.
- Inside a frame every byte belongs to the frame, whatever its value: the values 55, 170 and 200
  occur inside float64s. After the 25 bytes that follow the header, the frame is decoded and
  yielded **without judging it**: non-finite numbers, an unreachable position, an angle outside
  ``[0, 2π)`` or a power other than 1–3 are the shot interpreter's to reject (DESIGN: such a shot
  is receipted, never executed, and the error is signalled).
- A partial frame whose bytes stop coming is abandoned: when ``feed`` is given the time, a frame
  whose header arrived more than ``frame_timeout_us`` earlier is dropped before new bytes are
  looked at (default 0.2 s: a whole frame takes 2.3 ms at 115200 baud, and a resend comes only
  after the 0.5 s receipt timeout, so a resent frame never completes a stale one).
- A stray 170 in line noise swallows the next 25 bytes; what comes out is almost surely a shot
  that fails validation. That is the price of a checksum-free protocol, and the reason the
  interpreter validates every field.

Runs on MicroPython unchanged (``struct``, no dataclasses, no typing at run time). On a board
whose MicroPython floats are single precision, ``struct`` still reads and writes float64 on the
wire; the values are rounded to float32 (≈ 0.1 µm at table scale), which the robot cannot feel.
"""

import struct

from firmware.compat import const

SHOT_REQUEST = const(55)
RECEIPT = const(200)
SHOT_HEADER = const(170)
SHOT_FRAME_LENGTH = const(26)  # header + 3 × float64 + power byte
_SHOT_FORMAT = "<BdddB"  # little-endian, no padding: 1 + 8 + 8 + 8 + 1 = 26 bytes

REQUEST_BYTES = bytes([SHOT_REQUEST])
RECEIPT_BYTES = bytes([RECEIPT])

# Which bytes each end expects (anything else is garbage to it).
FROM_PC = (RECEIPT, SHOT_HEADER)  # what the µC receives
FROM_MCU = (SHOT_REQUEST, RECEIPT)  # what the PC receives
ANY = (SHOT_REQUEST, RECEIPT, SHOT_HEADER)

DEFAULT_FRAME_TIMEOUT_US = const(200000)

KIND_REQUEST = "request"
KIND_RECEIPT = "receipt"
KIND_SHOT = "shot"


class Signal:
    """A one-byte message: a shot request or a receipt."""

    def __init__(self, kind, byte):
        self.kind = kind
        self.byte = byte

    def __eq__(self, other):
        return isinstance(other, Signal) and other.kind == self.kind

    def __hash__(self):
        return self.byte

    def __repr__(self):
        return f"Signal({self.kind})"


REQUEST_MESSAGE = Signal(KIND_REQUEST, SHOT_REQUEST)
RECEIPT_MESSAGE = Signal(KIND_RECEIPT, RECEIPT)


class Shot:
    """A shot frame as received: x, y (m), angle (rad), power (byte); not validated here."""

    kind = KIND_SHOT

    def __init__(self, x, y, angle, power):
        self.x = x
        self.y = y
        self.angle = angle
        self.power = power

    def __eq__(self, other):
        if not isinstance(other, Shot):
            return False
        # Compare the wire bytes so that NaN frames compare equal to themselves.
        return encode_shot(self.x, self.y, self.angle, self.power) == encode_shot(
            other.x, other.y, other.angle, other.power
        )

    def __hash__(self):
        return hash(encode_shot(self.x, self.y, self.angle, self.power))

    def __repr__(self):
        return f"Shot(x={self.x!r}, y={self.y!r}, angle={self.angle!r}, power={self.power!r})"

    def to_bytes(self):
        return encode_shot(self.x, self.y, self.angle, self.power)


def encode_shot(x: float, y: float, angle: float, power: int) -> bytes:
    """The 26-byte shot frame: 170, x, y, angle as float64 little-endian, power as a byte.

    Encodes any float (NaN and infinities included, so tests can send bad frames); ``power``
    must fit in a byte (``ValueError`` otherwise).
    """
    if not 0 <= power <= 255:
        raise ValueError(f"power {power!r} does not fit in one byte")
    return struct.pack(_SHOT_FORMAT, SHOT_HEADER, x, y, angle, power)


def decode_shot(frame: bytes) -> Shot:
    """The Shot of one 26-byte frame starting with 170 (``ValueError`` for anything else)."""
    if len(frame) != SHOT_FRAME_LENGTH or frame[0] != SHOT_HEADER:
        raise ValueError("not a shot frame: need 26 bytes starting with 170")
    _, x, y, angle, power = struct.unpack(_SHOT_FORMAT, frame)
    return Shot(x, y, angle, power)


class Parser:
    """Incremental receiver: feed it any chunks; it returns the complete messages in them.

    ``accept``: the header bytes this end expects (``FROM_PC`` on the µC, ``FROM_MCU`` on the
    PC); ``frame_timeout_us``: how long a partial shot frame may wait for its remaining bytes.
    """

    def __init__(self, accept=ANY, frame_timeout_us=DEFAULT_FRAME_TIMEOUT_US):
        for byte in accept:
            if byte not in ANY:
                raise ValueError(f"accept holds {byte!r}, not a header of the protocol")
        self._accept_request = SHOT_REQUEST in accept
        self._accept_receipt = RECEIPT in accept
        self._accept_shot = SHOT_HEADER in accept
        self.frame_timeout_us = frame_timeout_us
        self._frame = bytearray(SHOT_FRAME_LENGTH)
        self._filled = 0  # bytes of the current frame so far; 0 = outside a frame
        self._frame_started_us = 0
        self.garbage = 0  # bytes dropped so far (unexpected bytes, abandoned frames)

    @property
    def in_frame(self) -> bool:
        """True while a shot frame has started and is not yet complete."""
        return self._filled > 0

    def reset(self) -> None:
        """Forget any partial frame."""
        self.garbage += self._filled
        self._filled = 0

    def feed(self, data: bytes, now_us: int | None = None) -> list:
        """Messages completed by ``data`` (``Signal``/``Shot``), in order of arrival.

        ``now_us``: the current time in µs, to abandon a stale partial frame first; without it
        partial frames never time out.
        """
        if (
            now_us is not None
            and self._filled
            and now_us - self._frame_started_us > self.frame_timeout_us
        ):
            self.reset()
        out = []
        frame = self._frame
        for byte in data:
            if self._filled:
                frame[self._filled] = byte
                self._filled += 1
                if self._filled == SHOT_FRAME_LENGTH:
                    self._filled = 0
                    out.append(decode_shot(bytes(frame)))
            elif byte == SHOT_HEADER and self._accept_shot:
                frame[0] = byte
                self._filled = 1
                self._frame_started_us = 0 if now_us is None else now_us
            elif byte == RECEIPT and self._accept_receipt:
                out.append(RECEIPT_MESSAGE)
            elif byte == SHOT_REQUEST and self._accept_request:
                out.append(REQUEST_MESSAGE)
            else:
                self.garbage += 1
        return out
