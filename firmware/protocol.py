"""The µC ↔ PC byte protocol (seed §9.1, DESIGN.md): its one codec, used by both ends.

Two versions share the wire. **v1** is the seed's, spoken by every board and PC; **v2** frames
every message with a length, a sequence number and a CRC-16, in the style of Klipper's message
blocks. Each end speaks v1 until the other has announced v2 (``firmware.link`` negotiates).

v1 (the seed's frames)::

    shot request  µC → PC   1 byte   55
    receipt       both ways 1 byte   200
    shot          PC → µC  26 bytes  170, x, y, angle (IEEE-754 float64 little-endian, 8 bytes
                                     each), power (unsigned byte: 1, 2 or 3)

v2 (one frame layout for every message; 7 to 64 bytes)::

    offset  bytes  field
    0       1      START  126 (0x7e, "~")
    1       1      LEN    bytes of the whole frame, START to END: 7 + payload (7..64)
    2       1      SEQ    sequence number 0..255 of the sender; a resend keeps it; a receipt
                          carries the SEQ of the frame it answers
    3       1      TYPE   1 hello, 2 shot request, 3 receipt, 4 shot, 5 error report, 6 stop
    4       LEN-7  PAYLOAD
    LEN-3   2      CRC    CRC-16/CCITT-FALSE (poly 0x1021, init 0xffff, no reflection, no final
                          xor; check value 0x29b1) of LEN, SEQ, TYPE and PAYLOAD, big-endian
    LEN-1   1      END    127 (0x7f)

    payloads  hello    80 66 ("PB"), highest version spoken (2), flags (bit 0: "I have heard
                       your hello"; bit 1: "answer me", a probe): LEN 11, SEQ 0
              request  none: LEN 7 (µC → PC)
              receipt  none: LEN 7 (both ways; SEQ = the SEQ receipted)
              shot     x, y, angle float64 little-endian, power byte: LEN 32 (PC → µC)
              error    one code byte (``ERROR_CODES``): LEN 8 (µC → PC)
              stop     none: LEN 7 (PC → µC): the emergency stop, acted on as a stop button

The stop is v2 only (the seed's v1 has no such message). The PC sends it as a v2 frame whatever
was negotiated, with a SEQ that keeps the frame clean for v1, so a seed board drops it as
garbage (and never receipts it) while any v2 board acts on it; since it may come before any
hello, a stop does not turn the receiver's v1 off.

API::

    encode_shot(x, y, angle, power) -> bytes        # the 26-byte v1 shot frame
    REQUEST_BYTES, RECEIPT_BYTES                    # b"\\x37", b"\\xc8"
    encode_frame(type, seq, payload) -> bytes       # any v2 frame; encode_hello/_request/
                                                    # _receipt/_shot_v2/_error/_stop for each
    p = Parser(accept=FROM_PC, v2=True)             # the µC's receiver (FROM_MCU on the PC)
    p.v1                                            # v1 bytes read as messages (see below)
    for message in p.feed(chunk, now_us):           # any chunk of bytes, any split
        message.kind       # "request" | "receipt" | "shot" | "hello" | "error" | "stop"
        message.version    # 1 or 2; message.seq: the v2 SEQ (None in v1)
        message.x, .y, .angle, .power               # shots only, exactly as on the wire
    p.garbage, p.bad_frames                         # bytes dropped; v2 candidates rejected

How the parser decides (these are this codec's rules):

- Outside a frame, each byte is looked at alone. With ``v2``, START begins a v2 candidate. With
  ``v1`` (the default), a byte in ``accept`` that is ``SHOT_REQUEST`` or ``RECEIPT`` is that
  message and ``SHOT_HEADER`` starts a v1 frame. Any other byte is garbage and is dropped. A byte
  the receiver does not expect (not in ``accept``) is garbage too: the µC's parser ignores 55,
  the PC's parser ignores 170 and so never swallows bytes after one.
- Inside a v1 frame every byte belongs to the frame, whatever its value: the values 55, 170 and
  200 occur inside float64s. After the 25 bytes that follow the header, the frame is decoded and
  yielded **without judging it**: non-finite numbers, an unreachable position, an angle outside
  ``[0, 2π)`` or a power other than 1–3 are the shot interpreter's to reject (DESIGN: such a
  shot is receipted, never executed, and the error is signalled). A stray 170 in line noise
  swallows the next 25 bytes: the price of a checksum-free protocol, and the reason the
  interpreter validates every field and ``firmware.link`` turns v1 off once v2 is agreed.
- A v2 candidate is a frame only if its LEN is 7..64, its END byte is 127, its CRC matches, its
  TYPE is one this end receives and its payload has that type's length. Any failure drops just
  the START byte (one byte of garbage, one ``bad_frames``) and the scan restarts at the next
  byte, so a real frame that begins inside a rejected candidate is still found. Random bytes
  pass all of this with a probability below 2⁻¹⁶ per START byte.
- A partial frame whose bytes stop coming is abandoned: when ``feed`` is given the time, a
  partial frame whose first byte arrived more than ``frame_timeout_us`` earlier is dropped (a v1
  frame whole, a v2 candidate by its START byte, then the rest rescanned) before new bytes are
  looked at (default 0.2 s: a whole frame takes at most 5.6 ms at 115200 baud, and a resend
  comes only after the 0.5 s receipt timeout, so a resent frame never completes a stale one).
  ``feed(b"", now_us)`` applies the timeout alone.
- Mode changes take effect at the frame that causes them, so the rest of the same chunk is
  read in the new mode: a v2 data frame (not a hello) turns ``v1`` off, since a peer that sends
  v2 data has heard our hello and its seed-looking bytes are noise from then on; a hello with
  heard = 0 turns ``v1`` on again, since its sender (re)started and speaks v1 until it hears us.
- The hello frames (every flag) hold no byte 55, 170 or 200, so a v1-only peer drops them as
  garbage; ``clean_for_v1`` tests that for any frame. ``seed_ignored`` counts the 55s (PC) or
  170s (µC) dropped while v1 is off: a sign that the peer may speak v1 again.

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
_SHOT_PAYLOAD_FORMAT = "<dddB"  # the v2 shot payload: 25 bytes

REQUEST_BYTES = bytes([SHOT_REQUEST])
RECEIPT_BYTES = bytes([RECEIPT])
V1_BYTES = (SHOT_REQUEST, RECEIPT, SHOT_HEADER)  # every byte a v1 end reads as a message

# Which bytes each end expects (anything else is garbage to it).
FROM_PC = (RECEIPT, SHOT_HEADER)  # what the µC receives
FROM_MCU = (SHOT_REQUEST, RECEIPT)  # what the PC receives
ANY = (SHOT_REQUEST, RECEIPT, SHOT_HEADER)

DEFAULT_FRAME_TIMEOUT_US = const(200000)

# v2 framing
V2_START = const(0x7E)
V2_END = const(0x7F)
V2_OVERHEAD = const(7)  # START, LEN, SEQ, TYPE, CRC (2), END
V2_MIN_LENGTH = const(7)
V2_MAX_LENGTH = const(64)
TYPE_HELLO = const(1)
TYPE_REQUEST = const(2)
TYPE_RECEIPT = const(3)
TYPE_SHOT = const(4)
TYPE_ERROR = const(5)
TYPE_STOP = const(6)
HELLO_MAGIC = b"PB"
VERSION = const(2)  # the highest version this codec speaks
HELLO_HEARD = const(1)  # hello flag bit: the sender has heard the receiver's hello
HELLO_PROBE = const(2)  # hello flag bit: answer with a hello (do you still speak v2?)
# Error report codes (µC → PC): the controller's error codes, by their byte on the wire.
ERROR_CODES = ("other", "bad_shot", "no_receipt", "no_shot", "homing_failed")

KIND_REQUEST = "request"
KIND_RECEIPT = "receipt"
KIND_SHOT = "shot"
KIND_HELLO = "hello"
KIND_ERROR = "error"
KIND_STOP = "stop"


def crc16(data, start=0, end=None) -> int:
    """CRC-16/CCITT-FALSE of ``data[start:end]`` (poly 0x1021, init 0xffff): "123456789" →
    0x29b1."""
    if end is None:
        end = len(data)
    crc = 0xFFFF
    for k in range(start, end):
        crc ^= data[k] << 8
        for _ in range(8):
            if crc & 0x8000:
                crc = ((crc << 1) ^ 0x1021) & 0xFFFF
            else:
                crc = (crc << 1) & 0xFFFF
    return crc


class Signal:
    """A message without numbers: a shot request or a receipt (v1: one byte; v2: a frame)."""

    def __init__(self, kind, byte, seq=None, version=1):
        self.kind = kind
        self.byte = byte
        self.seq = seq
        self.version = version

    def __eq__(self, other):
        return (
            isinstance(other, Signal)
            and other.kind == self.kind
            and other.seq == self.seq
            and other.version == self.version
        )

    def __hash__(self):
        return self.byte

    def __repr__(self):
        if self.version == 1:
            return f"Signal({self.kind})"
        return f"Signal({self.kind}, seq={self.seq})"


REQUEST_MESSAGE = Signal(KIND_REQUEST, SHOT_REQUEST)
RECEIPT_MESSAGE = Signal(KIND_RECEIPT, RECEIPT)


class Hello:
    """A v2 version announcement: the highest version spoken, whether the sender has heard the
    receiver's hello, and whether it asks for a hello back (a probe)."""

    kind = KIND_HELLO
    seq = 0

    def __init__(self, version, heard, probe=False):
        self.version = version
        self.heard = heard
        self.probe = probe

    def __eq__(self, other):
        return isinstance(other, Hello) and (other.version, other.heard, other.probe) == (
            self.version,
            self.heard,
            self.probe,
        )

    def __hash__(self):
        return self.version * 4 + (1 if self.heard else 0) + (2 if self.probe else 0)

    def __repr__(self):
        tail = ", probe=True" if self.probe else ""
        return f"Hello(version={self.version}, heard={self.heard}{tail})"


class ErrorReport:
    """A v2 error report from the µC: ``code`` (a name of ``ERROR_CODES``) and its SEQ."""

    kind = KIND_ERROR
    version = 2

    def __init__(self, code, seq):
        self.code = code
        self.seq = seq

    def __eq__(self, other):
        return isinstance(other, ErrorReport) and (other.code, other.seq) == (self.code, self.seq)

    def __hash__(self):
        return hash(self.code)

    def __repr__(self):
        return f"ErrorReport({self.code}, seq={self.seq})"


class Shot:
    """A shot frame as received: x, y (m), angle (rad), power (byte); not validated here.

    ``seq`` is the v2 SEQ (None for a v1 frame); ``version`` is 2 exactly when ``seq`` is set.
    """

    kind = KIND_SHOT

    def __init__(self, x, y, angle, power, seq=None):
        self.x = x
        self.y = y
        self.angle = angle
        self.power = power
        self.seq = seq
        self.version = 1 if seq is None else 2

    def __eq__(self, other):
        if not isinstance(other, Shot) or other.seq != self.seq:
            return False
        # Compare the wire bytes so that NaN frames compare equal to themselves.
        return encode_shot(self.x, self.y, self.angle, self.power) == encode_shot(
            other.x, other.y, other.angle, other.power
        )

    def __hash__(self):
        return hash(encode_shot(self.x, self.y, self.angle, self.power))

    def __repr__(self):
        tail = "" if self.seq is None else f", seq={self.seq}"
        return f"Shot(x={self.x!r}, y={self.y!r}, angle={self.angle!r}, power={self.power!r}{tail})"

    def to_bytes(self):
        """The frame of this shot: v1's 26 bytes, or the v2 frame when ``seq`` is set."""
        if self.seq is None:
            return encode_shot(self.x, self.y, self.angle, self.power)
        return encode_shot_v2(self.seq, self.x, self.y, self.angle, self.power)


def _check_power(power):
    if not 0 <= power <= 255:
        raise ValueError(f"power {power!r} does not fit in one byte")


def encode_shot(x: float, y: float, angle: float, power: int) -> bytes:
    """The 26-byte v1 shot frame: 170, x, y, angle as float64 little-endian, power as a byte.

    Encodes any float (NaN and infinities included, so tests can send bad frames); ``power``
    must fit in a byte (``ValueError`` otherwise).
    """
    _check_power(power)
    return struct.pack(_SHOT_FORMAT, SHOT_HEADER, x, y, angle, power)


def decode_shot(frame: bytes) -> Shot:
    """The Shot of one 26-byte v1 frame starting with 170 (``ValueError`` for anything else)."""
    if len(frame) != SHOT_FRAME_LENGTH or frame[0] != SHOT_HEADER:
        raise ValueError("not a shot frame: need 26 bytes starting with 170")
    _, x, y, angle, power = struct.unpack(_SHOT_FORMAT, frame)
    return Shot(x, y, angle, power)


def encode_frame(frame_type: int, seq: int, payload: bytes = b"") -> bytes:
    """One v2 frame: START, LEN, SEQ, TYPE, payload, CRC-16 (big-endian), END."""
    length = len(payload) + V2_OVERHEAD
    if length > V2_MAX_LENGTH:
        raise ValueError(f"payload of {len(payload)} bytes does not fit in a v2 frame")
    if not 0 <= seq <= 255 or not 0 <= frame_type <= 255:
        raise ValueError("seq and type must be bytes (0..255)")
    body = bytes([length, seq, frame_type]) + payload
    crc = crc16(body)
    return bytes([V2_START]) + body + bytes([crc >> 8, crc & 0xFF, V2_END])


def encode_hello(heard: bool, version: int = VERSION, probe: bool = False) -> bytes:
    """The hello frame: "PB", the highest version spoken, the heard and probe flags."""
    flags = (HELLO_HEARD if heard else 0) | (HELLO_PROBE if probe else 0)
    return encode_frame(TYPE_HELLO, 0, HELLO_MAGIC + bytes([version, flags]))


def encode_request(seq: int) -> bytes:
    return encode_frame(TYPE_REQUEST, seq)


def encode_receipt(seq: int) -> bytes:
    """The receipt of the frame numbered ``seq``."""
    return encode_frame(TYPE_RECEIPT, seq)


def encode_shot_v2(seq: int, x: float, y: float, angle: float, power: int) -> bytes:
    _check_power(power)
    return encode_frame(TYPE_SHOT, seq, struct.pack(_SHOT_PAYLOAD_FORMAT, x, y, angle, power))


def encode_stop(seq: int) -> bytes:
    """The emergency stop (PC → µC, v2 only)."""
    return encode_frame(TYPE_STOP, seq)


def error_byte(code: str) -> int:
    """The wire byte of an error code (0, "other", for a code the protocol has no byte for)."""
    for i in range(len(ERROR_CODES)):
        if ERROR_CODES[i] == code:
            return i
    return 0


def encode_error(seq: int, code: str) -> bytes:
    return encode_frame(TYPE_ERROR, seq, bytes([error_byte(code)]))


def clean_for_v1(frame) -> bool:
    """True when no byte of ``frame`` is one a v1 end reads as a message (55, 170, 200)."""
    for b in frame:
        if b == SHOT_REQUEST or b == RECEIPT or b == SHOT_HEADER:
            return False
    return True


_NOT_FOR_US = "not for us"  # a valid v2 frame of a type this end does not receive


class Parser:
    """Incremental receiver: feed it any chunks; it returns the complete messages in them.

    ``accept``: the v1 header bytes this end expects (``FROM_PC`` on the µC, ``FROM_MCU`` on the
    PC); the v2 types follow from it (a shot end also takes shots, a request end also takes
    requests and error reports; hellos and receipts as with 200). ``v2``: recognise v2 frames.
    ``v1`` (attribute, default True): read v1 bytes as messages. ``frame_timeout_us``: how long
    a partial frame may wait for its remaining bytes.
    """

    def __init__(self, accept=ANY, frame_timeout_us=DEFAULT_FRAME_TIMEOUT_US, v2=False):
        for byte in accept:
            if byte not in ANY:
                raise ValueError(f"accept holds {byte!r}, not a header of the protocol")
        self._accept_request = SHOT_REQUEST in accept
        self._accept_receipt = RECEIPT in accept
        self._accept_shot = SHOT_HEADER in accept
        self.frame_timeout_us = frame_timeout_us
        self.v2 = v2
        self.v1 = True
        self._buf = bytearray()  # bytes not yet decided: a partial frame at its start
        self._marks = []  # (index in _buf, arrival time in µs) of each chunk in _buf
        self.garbage = 0  # bytes dropped so far (unexpected bytes, bad or abandoned frames)
        self.bad_frames = 0  # v2 candidates rejected (length, END, CRC, type or payload)
        self.frames = 0  # v2 frames decoded
        self.seed_ignored = 0  # bytes that would be v1 messages, dropped because v1 is off

    @property
    def in_frame(self) -> bool:
        """True while a frame has started and is not yet complete."""
        return len(self._buf) > 0

    def reset(self) -> None:
        """Forget any partial frame (its bytes count as garbage)."""
        self.garbage += len(self._buf)
        self._buf = bytearray()
        self._marks = []

    def feed(self, data: bytes, now_us: int | None = None) -> list:
        """Messages completed by ``data``, in order of arrival.

        ``now_us``: the current time in µs, to abandon a stale partial frame first; without it
        partial frames never time out.
        """
        out = []
        if now_us is not None:
            self._expire(now_us, out)
        if data:
            self._marks.append((len(self._buf), 0 if now_us is None else now_us))
            self._buf.extend(data)
            self._scan(out)
        return out

    def _expire(self, now_us, out):
        while self._buf and now_us - self._marks[0][1] > self.frame_timeout_us:
            if self._buf[0] == SHOT_HEADER and self.v1 and self._accept_shot:
                drop = len(self._buf)  # a v1 frame is abandoned whole
            else:
                drop = 1  # a v2 candidate: a real frame may begin inside it
            self.garbage += drop
            self._drop(drop)
            self._scan(out)

    def _drop(self, count):
        self._buf = self._buf[count:]
        marks = []
        for start, t in self._marks:
            start -= count
            if start <= 0:
                marks = [(0, t)]  # the chunk the new first byte belongs to
            else:
                marks.append((start, t))
        self._marks = marks if self._buf else []

    def _scan(self, out):
        buf = self._buf
        n = len(buf)
        i = 0
        while i < n:
            b = buf[i]
            if b == V2_START and self.v2:
                if n - i < 2:
                    break
                length = buf[i + 1]
                if length < V2_MIN_LENGTH or length > V2_MAX_LENGTH:
                    self.garbage += 1
                    self.bad_frames += 1
                    i += 1
                    continue
                if n - i < length:
                    break
                message = self._decode(buf, i, length)
                if message is None:
                    self.garbage += 1
                    self.bad_frames += 1
                    i += 1
                    continue
                i += length
                if message is _NOT_FOR_US:
                    self.garbage += length
                    continue
                self.frames += 1
                out.append(message)
                if message.kind == KIND_STOP:
                    pass  # sent whatever was agreed: it says nothing of the peer's version
                elif message.kind != KIND_HELLO:
                    self.v1 = False  # the peer speaks v2 now: its seed bytes are noise
                elif not message.heard:
                    self.v1 = True  # the peer (re)started: it speaks v1 until it hears us
                continue
            if self.v1:
                if b == SHOT_HEADER and self._accept_shot:
                    if n - i < SHOT_FRAME_LENGTH:
                        break
                    out.append(decode_shot(bytes(buf[i : i + SHOT_FRAME_LENGTH])))
                    i += SHOT_FRAME_LENGTH
                    continue
                if b == RECEIPT and self._accept_receipt:
                    out.append(RECEIPT_MESSAGE)
                    i += 1
                    continue
                if b == SHOT_REQUEST and self._accept_request:
                    out.append(REQUEST_MESSAGE)
                    i += 1
                    continue
            elif (b == SHOT_REQUEST and self._accept_request) or (
                b == SHOT_HEADER and self._accept_shot
            ):
                self.seed_ignored += 1
            self.garbage += 1
            i += 1
        if i:
            self._drop(i)

    def _decode(self, buf, i, length):
        """The message of the v2 candidate ``buf[i:i+length]``; None if it is not a frame."""
        end = i + length
        if buf[end - 1] != V2_END:
            return None
        if crc16(buf, i + 1, end - 3) != (buf[end - 3] << 8) | buf[end - 2]:
            return None
        seq = buf[i + 2]
        frame_type = buf[i + 3]
        size = length - V2_OVERHEAD
        p = i + 4
        if frame_type == TYPE_HELLO:
            if size < 4 or buf[p] != HELLO_MAGIC[0] or buf[p + 1] != HELLO_MAGIC[1]:
                return None
            if buf[p + 2] < 2:
                return None  # a hello must announce version 2 or higher
            flags = buf[p + 3]
            return Hello(buf[p + 2], bool(flags & HELLO_HEARD), bool(flags & HELLO_PROBE))
        if frame_type == TYPE_RECEIPT:
            if size:
                return None
            return Signal(KIND_RECEIPT, RECEIPT, seq, 2) if self._accept_receipt else _NOT_FOR_US
        if frame_type == TYPE_REQUEST:
            if size:
                return None
            if not self._accept_request:
                return _NOT_FOR_US
            return Signal(KIND_REQUEST, SHOT_REQUEST, seq, 2)
        if frame_type == TYPE_SHOT:
            if size != 25:
                return None
            if not self._accept_shot:
                return _NOT_FOR_US
            x, y, angle, power = struct.unpack(_SHOT_PAYLOAD_FORMAT, bytes(buf[p : p + 25]))
            return Shot(x, y, angle, power, seq)
        if frame_type == TYPE_ERROR:
            if size != 1:
                return None
            if not self._accept_request:
                return _NOT_FOR_US
            code = buf[p]
            return ErrorReport(ERROR_CODES[code] if code < len(ERROR_CODES) else "other", seq)
        if frame_type == TYPE_STOP:
            if size:
                return None
            if not self._accept_shot:
                return _NOT_FOR_US
            return Signal(KIND_STOP, TYPE_STOP, seq, 2)
        return None
