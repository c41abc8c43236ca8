"""One end of the µC ↔ PC link, above the codec: which version to speak, sequence numbers,
duplicates; on the PC end also the rate limits and the link's health. Both ends run it (the µC
through ``communicator``, the PC through its bridge), on MicroPython and CPython alike.

Negotiation (v1 is the seed's protocol, v2 the framed one of ``protocol``):

- An end with v2 on announces itself with a hello (heard = 0) when it starts or reopens its
  port, and again before every request or shot it sends while it has not heard the other's
  hello. A hello holds no byte a v1 end reads as a message, so a v1-only peer just counts it
  as garbage and the link stays v1.
- A hello from the peer means the peer parses v2: from then on this end sends its *new*
  messages in v2 (``version`` 2). A hello with heard = 0 is answered with a hello heard = 1,
  and so is the first hello heard from a peer; nothing else is answered, so hellos never
  ping-pong. A hello with heard = 0 also means the peer (re)started: it speaks v1 until it hears
  us, so v1 bytes are read again and the record of its sequence numbers is forgotten.
- Receipts answer in the version of what they receipt, and the PC sends a shot in the version
  of the request it answers, so a peer is only ever sent v2 data after it has sent a hello or
  v2 data itself. The first v2 data frame from the peer turns v1 off (``agreed``): from then on
  the bytes 55, 170 and 200 are garbage, and random bytes can no longer make a message.
- A whole round of attempts without an answer (``give_up``) forgets the negotiation: the next
  message goes out in v1 after a fresh hello, so no end stays stranded on a version the other
  no longer speaks (a reflashed board, a PC restarted on older software).
- The µC's v2 frames (requests, error reports) take the next sequence number whose frame holds
  no byte 55, 170 or 200, so even a peer that stopped speaking v2 never misreads them.
- The emergency stop (PC → µC) is always a v2 frame, clean for v1, whatever was negotiated: a
  seed board drops it as garbage, a v2 board acts on it and receipts it in v2. It marks
  nothing as agreed (it may come before any hello).
- The PC only answers, so a board reflashed with seed firmware behind a port that stayed open
  would go unheard: its 55s are garbage once v2 is agreed. So when a 55 is dropped for that
  reason, the PC end probes (a hello asking for a hello back, at most once per
  ``probe_interval_us``); no v2 frame within ``probe_timeout_us`` forgets the negotiation, and
  the board's next resend is heard in v1. A v2 board answers the probe and nothing changes.

Sequence numbers: each end numbers its new requests, shots and error reports 0..255 (wrapping);
a resend keeps its number; a receipt carries the number it answers, and only that receipt
counts for a v2 message (a stale or stray receipt is ignored). A v2 request or shot whose
number is that of the last one of its kind is a resend: it is receipted again but not
delivered twice (``duplicates``).

PC end (``PcLink``): every request is receipted by the link itself; a v1 request within
``request_cooldown_us`` of the last accepted one is the same request (``requests_merged``; a
v2 one is told by its number, so a new press right after a cancel is never lost), and
v1 receipts are sent at most once per ``receipt_interval_us`` (a real resend comes only after
the µC's receipt timeout), so a flood of 55s gives a bounded number of requests and receipts.
``noisy(now)`` is true while ``noisy_bytes`` or more bytes of noise arrived in the last
``noisy_window_us``: garbage bytes, plus requests merged by the cooldown and receipts that
answer nothing (a seed link's noise looks like 55s and 200s). ``status(now)`` is the link's
counters for the dashboard.
"""

from firmware import protocol

ROLE_MCU = "mcu"
ROLE_PC = "pc"


class Outgoing:
    """A message this end sends until it is receipted: its kind, numbers, SEQ and attempts."""

    def __init__(self, kind, values=None):
        self.kind = kind
        self.values = values
        self.seq = None  # set at the first v2 send and kept by every resend
        self.version = 1  # of the last send
        self.attempts = 0
        self.receipted = False


class Link:
    """One end of the link. ``role``: ``ROLE_MCU`` or ``ROLE_PC``; ``write(bytes)`` sends;
    ``v2``: announce and speak v2 (False: the seed's v1 only, as an old board or PC)."""

    def __init__(self, role, write, v2=True, frame_timeout_us=protocol.DEFAULT_FRAME_TIMEOUT_US):
        if role not in (ROLE_MCU, ROLE_PC):
            raise ValueError(f"role {role!r} is neither {ROLE_MCU!r} nor {ROLE_PC!r}")
        self.role = role
        self._write = write
        self.v2 = v2
        accept = protocol.FROM_PC if role == ROLE_MCU else protocol.FROM_MCU
        self.parser = protocol.Parser(accept, frame_timeout_us, v2=v2)
        self.heard = False  # the peer's hello (or v2 data) was heard: it parses v2
        self._seq = 0
        self._seen = {}  # kind -> SEQ of the last v2 request/shot/error delivered
        self._answer_version = None  # version of the last request delivered (PC)
        self.duplicates = 0
        self.hellos_sent = 0
        self.stray_receipts = 0

    # -- state ------------------------------------------------------------------------------
    @property
    def version(self) -> int:
        """The version new messages go out in: 2 once the peer's hello was heard."""
        return 2 if self.heard else 1

    @property
    def agreed(self) -> bool:
        """True once the peer sent v2 data: v1 bytes are garbage from then on."""
        return self.v2 and not self.parser.v1

    @property
    def garbage(self) -> int:
        return self.parser.garbage

    def start(self) -> None:
        """Announce v2 (a hello, heard = 0) if this end speaks it."""
        if self.v2:
            self._send_hello(False)

    def reset(self) -> None:
        """Forget the negotiation and any partial frame (a reopened port), then announce."""
        self.parser.reset()
        self.forget()
        self.start()

    def forget(self) -> None:
        """Back to v1 until the peer's hello is heard again."""
        self.heard = False
        self.parser.v1 = True
        self._seen = {}
        self._answer_version = None

    # -- sending ----------------------------------------------------------------------------
    def _send_hello(self, heard):
        self.hellos_sent += 1
        self._write(protocol.encode_hello(heard))

    def _new_seq(self, encode):
        """The frame ``encode(seq)`` for the next SEQ whose frame is clean for v1 (or just the
        next SEQ if none of the 256 is)."""
        for k in range(1, 257):
            seq = (self._seq + k) & 0xFF
            frame = encode(seq)
            if protocol.clean_for_v1(frame):
                break
        if not protocol.clean_for_v1(frame):
            seq = (self._seq + 1) & 0xFF
            frame = encode(seq)
        self._seq = seq
        return seq, frame

    def _frame_of(self, out):
        """The bytes of one send of ``out`` in the version spoken now (a stop: always v2)."""
        if out.kind == protocol.KIND_STOP:
            if out.seq is None:
                out.seq, frame = self._new_seq(protocol.encode_stop)
                return frame
            return protocol.encode_stop(out.seq)
        if out.kind == protocol.KIND_REQUEST:
            if self.version == 2:
                if out.seq is None:
                    out.seq, frame = self._new_seq(protocol.encode_request)
                    return frame
                return protocol.encode_request(out.seq)
            return protocol.REQUEST_BYTES
        x, y, angle, power = out.values
        if self.version == 2 and self._answer_version != 1:
            if out.seq is None:
                self._seq = (self._seq + 1) & 0xFF
                out.seq = self._seq
            return protocol.encode_shot_v2(out.seq, x, y, angle, power)
        return protocol.encode_shot(x, y, angle, power)

    def send(self, out) -> None:
        """Send (or resend) ``out``; before a v1 send, a hello if v2 is on and unheard."""
        frame = self._frame_of(out)
        out.version = 2 if frame[0] == protocol.V2_START else 1
        out.attempts += 1
        if out.version == 1 and self.v2 and not self.heard:
            self._send_hello(False)
        self._write(frame)

    def request(self) -> Outgoing:
        """Send a shot request (µC); resend it with ``send``."""
        out = Outgoing(protocol.KIND_REQUEST)
        self.send(out)
        return out

    def shot(self, x, y, angle, power) -> Outgoing:
        """Send a shot (PC), in the version of the request it answers; resend with ``send``."""
        out = Outgoing(protocol.KIND_SHOT, (x, y, angle, power))
        self.send(out)
        return out

    def receipt(self, message) -> None:
        """Receipt a request or shot, in its own version."""
        if message.version == 2:
            self._write(protocol.encode_receipt(message.seq))
        else:
            self._write(protocol.RECEIPT_BYTES)

    def report_error(self, code) -> bool:
        """Report an error code to the PC (µC; v2 only: v1 has no such message)."""
        if self.version != 2:
            return False
        self._write(self._new_seq(lambda seq: protocol.encode_error(seq, code))[1])
        return True

    def answers(self, message, out) -> bool:
        """True when the receipt ``message`` is the answer to ``out``."""
        if out is None or message.kind != protocol.KIND_RECEIPT:
            return False
        if out.version == 2:
            return message.version == 2 and message.seq == out.seq
        return message.version == 1

    def give_up(self, out=None) -> None:
        """A whole round of sends went unanswered: forget a v2 negotiation (see above)."""
        if self.heard:
            self.forget()

    # -- receiving --------------------------------------------------------------------------
    def receive(self, data, now_us=None) -> list:
        """The messages in ``data`` for the application: hellos are handled here, resent v2
        frames are receipted here and dropped."""
        out = []
        for message in self.parser.feed(data, now_us):
            kind = message.kind
            if kind == protocol.KIND_HELLO:
                self._on_hello(message)
                continue
            if message.version == 2 and self.v2:
                if kind != protocol.KIND_STOP:  # a stop may come before any hello
                    self.heard = True  # it sends v2 only after hearing us, and parses v2
                if kind != protocol.KIND_RECEIPT:
                    if self._seen.get(kind) == message.seq:
                        self.duplicates += 1
                        if kind != protocol.KIND_ERROR:
                            self.receipt(message)
                        continue
                    self._seen[kind] = message.seq
            if kind == protocol.KIND_REQUEST:
                self._answer_version = message.version
            out.append(message)
        return out

    def _on_hello(self, hello):
        if not self.v2:
            return
        first = not self.heard
        self.heard = True
        if not hello.heard:  # it (re)started: the parser reads v1 again, and
            self._seen = {}  # its numbers start afresh
            self._send_hello(True)
        elif first or hello.probe:
            self._send_hello(True)


class PcLink(Link):
    """The PC's end: receipts requests itself, merges those within the cooldown, withholds v1
    receipts beyond one per interval, tracks the shot in flight and the link's noise.

    ``receive(data, now_us)`` returns the messages for the application: accepted requests, the
    receipt of the shot in flight, error reports."""

    def __init__(
        self,
        write,
        v2=True,
        frame_timeout_us=protocol.DEFAULT_FRAME_TIMEOUT_US,
        request_cooldown_us=1000000,
        receipt_interval_us=250000,
        noisy_bytes=32,
        noisy_window_us=10000000,
        probe_timeout_us=500000,
        probe_interval_us=2000000,
    ):
        Link.__init__(self, ROLE_PC, write, v2, frame_timeout_us)
        self.request_cooldown_us = request_cooldown_us
        self.receipt_interval_us = receipt_interval_us
        self.noisy_bytes = noisy_bytes
        self.noisy_window_us = noisy_window_us
        self.probe_timeout_us = probe_timeout_us
        self.probe_interval_us = probe_interval_us
        self.probes = 0  # probes sent
        self.fallbacks = 0  # negotiations forgotten for want of an answer to a probe
        self._probe_us = None  # when the unanswered probe went out
        self._last_probe_us = None
        self._seed_seen = 0
        self.pending = None  # the Outgoing shot waiting for its receipt
        self.stop_pending = None  # the Outgoing emergency stop, until receipted
        self.requests = 0  # accepted (delivered) requests
        self.requests_merged = 0  # requests within the cooldown of the last accepted one
        self.receipts_sent = 0
        self.receipts_withheld = 0
        self.board_error = None  # the last error code the board reported (v2)
        self.last_heard_us = None  # time of the last valid message
        self._last_request_us = None
        self._last_v1_receipt_us = None
        self._noise = []  # [t_us, bytes of noise] buckets of at most 0.5 s
        self._noise_seen = 0

    def send_shot(self, x, y, angle, power) -> Outgoing:
        """Send a shot and make it the one in flight; resend with ``send(link.pending)``."""
        self.pending = self.shot(x, y, angle, power)
        return self.pending

    def send_stop(self) -> Outgoing:
        """Send the emergency stop (a v2 frame, see above); resend with
        ``send(link.stop_pending)`` until ``stop_pending.receipted``."""
        self.stop_pending = Outgoing(protocol.KIND_STOP)
        self.send(self.stop_pending)
        return self.stop_pending

    def tick(self, now_us) -> None:
        """Time passes: an unanswered probe that is older than ``probe_timeout_us`` means the
        board no longer speaks v2 (call this regularly, as ``receive`` does)."""
        if self._probe_us is not None and now_us - self._probe_us > self.probe_timeout_us:
            self._probe_us = None
            self.fallbacks += 1
            self.forget()

    def _probe(self, now):
        seed = self.parser.seed_ignored
        if seed == self._seed_seen:
            return
        self._seed_seen = seed
        if not self.agreed or self._probe_us is not None:
            return
        if self._last_probe_us is not None and now - self._last_probe_us < self.probe_interval_us:
            return
        self._probe_us = self._last_probe_us = now
        self.probes += 1
        self.hellos_sent += 1
        self._write(protocol.encode_hello(True, probe=True))

    def receive(self, data, now_us=None) -> list:
        now = 0 if now_us is None else now_us
        out = []
        self.tick(now)  # first: a probe that went unanswered turns v1 on for these bytes
        frames = self.parser.frames
        messages = Link.receive(self, data, now_us)
        if self.parser.frames != frames:
            self._probe_us = None  # any v2 frame answers a probe
        self._probe(now)
        for message in messages:
            self.last_heard_us = now
            kind = message.kind
            if kind == protocol.KIND_REQUEST:
                self._receipt_request(message, now)
                last = self._last_request_us
                # v1 has no numbers: a 55 within the cooldown is the µC's resend (or noise). A
                # v2 resend keeps its number (dropped above as a duplicate), so a v2 request
                # with a new number is a new press (cancel, then take shot again), however soon.
                if (message.version == 1 and last is not None
                        and now - last < self.request_cooldown_us):
                    self.requests_merged += 1
                    continue
                self._last_request_us = now
                self.requests += 1
                out.append(message)
            elif kind == protocol.KIND_RECEIPT:
                stop = self.stop_pending
                if stop is not None and not stop.receipted and self.answers(message, stop):
                    stop.receipted = True  # the caller sees it on stop_pending
                elif (
                    self.pending is not None
                    and not self.pending.receipted
                    and self.answers(message, self.pending)
                ):
                    self.pending.receipted = True
                    out.append(message)
                else:
                    self.stray_receipts += 1
            else:
                if kind == protocol.KIND_ERROR:
                    self.board_error = message.code
                out.append(message)
        self._count_noise(now)
        return out

    def _receipt_request(self, message, now):
        if message.version == 1:
            last = self._last_v1_receipt_us
            if last is not None and now - last < self.receipt_interval_us:
                self.receipts_withheld += 1
                return
            self._last_v1_receipt_us = now
        self.receipts_sent += 1
        self.receipt(message)

    def noise(self) -> int:
        """Bytes of noise so far: garbage, merged requests, receipts that answer nothing."""
        return self.parser.garbage + self.requests_merged + self.stray_receipts

    def _count_noise(self, now):
        total = self.noise()
        added = total - self._noise_seen
        if added <= 0:
            return
        self._noise_seen = total
        if self._noise and now - self._noise[-1][0] < 500000:
            self._noise[-1][1] += added
        else:
            self._noise.append([now, added])
        while self._noise and now - self._noise[0][0] > self.noisy_window_us:
            self._noise.pop(0)

    def recent_noise(self, now_us) -> int:
        """Bytes of noise that arrived in the last ``noisy_window_us``."""
        total = 0
        for t, count in self._noise:
            if now_us - t <= self.noisy_window_us:
                total += count
        return total

    def noisy(self, now_us) -> bool:
        return self.recent_noise(now_us) >= self.noisy_bytes

    def status(self, now_us) -> dict:
        """The link's figures: protocol version, garbage, noise warning, requests, receipts."""
        return {
            "protocol": self.version,
            "agreed": self.agreed,
            "garbage": self.parser.garbage,
            "noise_recent": self.recent_noise(now_us),
            "noisy": self.noisy(now_us),
            "bad_frames": self.parser.bad_frames,
            "duplicates": self.duplicates,
            "requests": self.requests,
            "requests_merged": self.requests_merged,
            "receipts_sent": self.receipts_sent,
            "receipts_withheld": self.receipts_withheld,
            "stray_receipts": self.stray_receipts,
            "board_error": self.board_error,
            "probes": self.probes,
            "fallbacks": self.fallbacks,
        }
