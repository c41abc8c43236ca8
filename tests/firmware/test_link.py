"""The link above the codec: version negotiation (v1↔v1, v1↔v2, v2↔v2, lost hellos, restarts),
sequence numbers and duplicates, and the PC end's rate limits and noise warning."""

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware import protocol
from firmware.link import ROLE_MCU, ROLE_PC, Link, PcLink

MS = 1000
S = 1_000_000


class Wire:
    """A µC end and a PC end joined back to back; bytes move when ``pump`` is called.

    ``drop(direction, data) -> bool`` may lose a write in flight (direction "up" is µC → PC).
    """

    def __init__(self, mcu_v2=True, pc_v2=True, pc_class=PcLink, drop=None, **pc_kw):
        self.up = []  # µC → PC writes in flight
        self.down = []
        self.drop = drop or (lambda direction, data: False)
        self.log = []  # (direction, bytes) of everything delivered
        self.now = 0
        self.mcu = Link(ROLE_MCU, lambda d: self._send("up", d), v2=mcu_v2)
        if pc_class is PcLink:
            self.pc = PcLink(lambda d: self._send("down", d), v2=pc_v2, **pc_kw)
        else:
            self.pc = pc_class(ROLE_PC, lambda d: self._send("down", d), v2=pc_v2)
        self.at_mcu = []  # messages delivered to each application
        self.at_pc = []

    def _send(self, direction, data):
        if not self.drop(direction, data):
            (self.up if direction == "up" else self.down).append(bytes(data))

    def pump(self, rounds=10):
        """Deliver what is in flight, each direction's writes joined in one read (as a real
        port does: a hello and a request arrive together), until both ends are quiet."""
        for _ in range(rounds):
            if not self.up and not self.down:
                return
            up, self.up = b"".join(self.up), []
            down, self.down = b"".join(self.down), []
            if up:
                self.log.append(("up", up))
                self.at_pc += self.pc.receive(up, self.now)
            if down:
                self.log.append(("down", down))
                self.at_mcu += self.mcu.receive(down, self.now)
        raise AssertionError("the ends never fell quiet (hellos ping-pong?)")

    def kinds(self, where):
        return [m.kind for m in where]

    def bytes_to(self, direction):
        return b"".join(d for w, d in self.log if w == direction)


def exchange(wire, shot=(0.5, 0.5, 1.0, 2)):
    """One request → receipt → shot → receipt round; returns (request, shot) as sent."""
    wire.now += 2 * S
    request = wire.mcu.request()
    wire.pump()
    requests = [m for m in wire.at_pc if m.kind == "request"]
    receipts = [m for m in wire.at_mcu if m.kind == "receipt"]
    assert requests and receipts, (wire.at_pc, wire.at_mcu)
    assert wire.mcu.answers(receipts[-1], request)
    out = wire.pc.send_shot(*shot)
    wire.pump()
    shots = [m for m in wire.at_mcu if m.kind == "shot"]
    assert shots and (shots[-1].x, shots[-1].y, shots[-1].angle, shots[-1].power) == shot
    wire.mcu.receipt(shots[-1])
    wire.pump()
    assert out.receipted
    return request, out


def test_v2_to_v2_negotiates_and_then_speaks_v2_only():
    wire = Wire()
    wire.mcu.start()  # the board powers on first
    wire.pump()
    wire.pc.start()  # then the PC opens its port
    wire.pump()
    assert wire.mcu.version == 2 and wire.pc.version == 2
    request, shot = exchange(wire)
    assert request.version == 2 and shot.version == 2
    assert wire.mcu.agreed and wire.pc.agreed  # v1 bytes are garbage to both now
    assert wire.kinds(wire.at_pc + wire.at_mcu).count("hello") == 0  # hellos stay in the link
    # board: hello, answer to the PC's first hello, answer to its opening; PC: answer, opening
    assert (wire.mcu.hellos_sent, wire.pc.hellos_sent) == (3, 2)


def test_v2_to_v2_when_both_start_at_once():
    wire = Wire()
    wire.mcu.start()
    wire.pc.start()
    wire.pump()
    request, shot = exchange(wire)
    assert (request.version, shot.version) == (2, 2)


def test_v1_board_and_v2_pc_speak_v1():
    wire = Wire(mcu_v2=False)
    wire.mcu.start()
    wire.pc.start()
    wire.pump()
    request, shot = exchange(wire)
    assert (request.version, shot.version) == (1, 1)
    # the board only ever saw the PC's hellos (garbage to it) and seed bytes
    seed_board = protocol.Parser(protocol.FROM_PC)
    kinds = [m.kind for m in seed_board.feed(wire.bytes_to("down"))]
    assert kinds == ["receipt", "shot"]
    assert wire.mcu.garbage == seed_board.garbage > 0  # the hellos


def test_v2_board_and_v1_pc_speak_v1():
    wire = Wire(pc_v2=False)
    wire.mcu.start()
    wire.pc.start()
    wire.pump()
    for _ in range(3):
        request, shot = exchange(wire)
        assert (request.version, shot.version) == (1, 1)
    # a seed PC reads exactly the seed's messages: the board's hellos are garbage to it
    seed_pc = protocol.Parser(protocol.FROM_MCU)
    assert [m.kind for m in seed_pc.feed(wire.bytes_to("up"))] == ["request", "receipt"] * 3
    assert wire.mcu.hellos_sent == 4  # at start and before each request: the PC never answers


def test_v1_to_v1_is_the_seed_protocol_byte_for_byte():
    wire = Wire(mcu_v2=False, pc_v2=False)
    wire.mcu.start()
    wire.pc.start()
    exchange(wire, shot=(1.0, 0.5, 3.0, 3))
    assert wire.bytes_to("up") == b"\x37\xc8"
    assert wire.bytes_to("down") == b"\xc8" + protocol.encode_shot(1.0, 0.5, 3.0, 3)


def drop_first(matching):
    lost = []

    def drop(direction, data):
        if not lost and matching(direction, data):
            lost.append(data)
            return True
        return False

    return drop, lost


def is_hello(data, heard=None):
    hellos = [protocol.encode_hello(False), protocol.encode_hello(True)]
    if heard is not None:
        hellos = [protocol.encode_hello(heard)]
    return data in hellos


def test_a_lost_answer_to_a_hello_still_negotiates_on_the_next_request():
    drop, lost = drop_first(lambda d, data: d == "down" and is_hello(data, heard=True))
    wire = Wire(drop=drop)
    wire.mcu.start()
    wire.pump()
    assert lost and wire.mcu.version == 1  # the board has not heard the PC
    request, shot = exchange(wire)  # hello + 55 again: answered in v1, hello heard
    assert request.version == 1
    request, shot = exchange(wire)
    assert (request.version, shot.version) == (2, 2)


def test_a_lost_final_hello_leaves_no_end_stranded():
    # PC opens, board answers, the PC's closing hello is lost: the board never heard that the
    # PC heard it, but v2 data from the PC is enough.
    drop, lost = drop_first(lambda d, data: d == "down" and is_hello(data, heard=True))
    wire = Wire(drop=drop)
    wire.pc.start()
    wire.pump()
    for _ in range(2):
        request, shot = exchange(wire)
    assert lost and wire.mcu.agreed and wire.pc.agreed


def test_a_board_restart_renegotiates_and_its_fresh_numbers_are_not_duplicates():
    wire = Wire()
    wire.mcu.start()
    wire.pc.start()
    wire.pump()
    first, _ = exchange(wire)
    wire.mcu = Link(ROLE_MCU, lambda d: wire._send("up", d))  # power cycle: seq from 0 again
    wire.mcu.start()
    wire.pump()
    again, _ = exchange(wire)
    assert again.version == 2 and again.seq == first.seq  # same number, a new request
    assert sum(m.kind == "request" for m in wire.at_pc) == 2 and wire.pc.duplicates == 0


def test_a_board_restart_whose_hello_is_lost_is_heard_at_its_request():
    wire = Wire()
    wire.mcu.start()
    wire.pc.start()
    wire.pump()
    exchange(wire)
    assert wire.pc.agreed  # the PC reads no v1 any more ...
    wire.mcu = Link(ROLE_MCU, lambda d: wire._send("up", d))
    wire.mcu.start()
    wire.up.clear()  # ... and the restarted board's hello is lost
    request, _ = exchange(wire)  # its request goes out after a fresh hello, so it is heard
    assert request.version == 1


def test_a_pc_that_went_seed_only_is_reached_after_one_failed_round():
    wire = Wire()
    wire.mcu.start()
    wire.pc.start()
    wire.pump()
    exchange(wire)
    wire.pc = PcLink(lambda d: wire._send("down", d), v2=False)  # PC restarted, old software
    wire.now += 2 * S
    out = wire.mcu.request()
    for _ in range(5):
        wire.pump()
        wire.mcu.send(out)  # the board's resends
    wire.pump()
    assert wire.pc.requests == 0  # v2 frames: garbage to it
    seed_pc = protocol.Parser(protocol.FROM_MCU)
    assert seed_pc.feed(b"".join(d for w, d in wire.log[-6:] if w == "up")) == []
    wire.mcu.give_up(out)  # the round failed: back to v1 with a hello
    request, shot = exchange(wire)
    assert (request.version, shot.version) == (1, 1)


def test_a_board_reflashed_with_seed_firmware_behind_an_open_port_is_heard_again():
    wire = Wire()
    wire.pc.start()
    wire.pump()
    exchange(wire)
    assert wire.pc.agreed  # a seed 55 is garbage to the PC now
    wire.mcu = Link(ROLE_MCU, lambda d: wire._send("up", d), v2=False)  # reflashed, same port
    wire.now += 2 * S
    out = wire.mcu.request()
    wire.pump()
    assert wire.pc.requests == 1 and wire.pc.probes == 1  # not heard, but probed
    wire.now += 500 * MS + 1  # the board's receipt timeout: no answer to the probe either
    wire.mcu.send(out)
    wire.pump()
    assert wire.pc.fallbacks == 1 and wire.pc.requests == 2  # the resend is heard in v1
    request, shot = exchange(wire)
    assert (request.version, shot.version) == (1, 1)


def test_a_v2_board_answers_the_probe_and_nothing_changes():
    wire = Wire()
    wire.pc.start()
    wire.pump()
    exchange(wire)
    for _ in range(10):  # line noise that looks like seed requests, for 5 s
        wire.now += 500 * MS
        wire.at_pc += wire.pc.receive(b"\x37", wire.now)
        wire.pump()
    assert wire.pc.probes == 3  # at most one probe per 2 s
    assert wire.pc.fallbacks == 0 and wire.pc.agreed
    request, shot = exchange(wire)
    assert (request.version, shot.version) == (2, 2)


def test_board_frames_never_hold_a_seed_byte():
    sent = []
    mcu = Link(ROLE_MCU, sent.append)
    mcu.heard = True
    for _ in range(600):
        mcu.request()
        mcu.report_error("no_shot")
    assert all(protocol.clean_for_v1(frame) for frame in sent)
    assert len({f[2] for f in sent}) > 100  # the numbers still run through most values


def test_a_resent_shot_is_receipted_again_but_delivered_once():
    drop, lost = drop_first(lambda d, data: d == "up" and data[3:4] == b"\x03")
    wire = Wire()
    wire.pc.start()
    wire.pump()
    exchange(wire)
    wire.drop = drop  # the next receipt from the board is lost
    wire.at_mcu.clear()
    out = wire.pc.send_shot(0.3, 0.3, 0.3, 1)
    wire.pump()
    wire.mcu.receipt(wire.at_mcu[-1])  # this receipt is lost
    wire.pump()
    assert lost and not out.receipted
    wire.pc.send(out)  # the PC resends: same number
    wire.pump()
    assert out.receipted  # the link receipted the resend itself ...
    assert [m.kind for m in wire.at_mcu] == ["shot"]  # ... and did not deliver it again
    assert wire.mcu.duplicates == 1


def test_a_resent_request_is_one_request():
    drop, lost = drop_first(lambda d, data: d == "down" and data[3:4] == b"\x03")
    wire = Wire(request_cooldown_us=0)  # no rate limit: only the numbers decide
    wire.pc.start()
    wire.pump()
    exchange(wire)
    wire.drop = drop  # the next receipt from the PC is lost
    wire.at_pc.clear()
    wire.at_mcu.clear()
    out = wire.mcu.request()
    wire.pump()
    wire.mcu.send(out)
    wire.pump()
    assert lost and [m.kind for m in wire.at_pc] == ["request"] and wire.pc.duplicates == 1
    assert [m.kind for m in wire.at_mcu] == ["receipt"]


def test_a_new_v2_request_right_after_the_last_is_delivered():
    # A press, cancel, press again within the request cooldown (the dashboard's game take
    # shot cancels the machine's wait and presses at once): the second request has a new
    # number, so it is a new request, not the first one's resend. Merged, it was receipted
    # (the machine waited for a shot) but never handed to the PC, which planned nothing.
    wire = Wire(request_cooldown_us=S)
    wire.pc.start()
    wire.pump()
    exchange(wire)
    wire.at_pc.clear()
    wire.now += 2 * S
    first = wire.mcu.request()
    wire.pump()
    wire.now += 300 * MS
    second = wire.mcu.request()
    wire.pump()
    assert first.seq != second.seq and first.version == second.version == 2
    assert [m.kind for m in wire.at_pc] == ["request", "request"]
    assert wire.pc.requests_merged == 0 and wire.pc.duplicates == 0


def test_a_stale_receipt_does_not_answer_a_v2_message():
    wire = Wire()
    wire.pc.start()
    wire.pump()
    first, _ = exchange(wire)
    out = wire.mcu.request()
    stale = protocol.Signal("receipt", 200, first.seq, 2)
    assert not wire.mcu.answers(stale, out)
    assert wire.mcu.answers(protocol.Signal("receipt", 200, out.seq, 2), out)


def test_board_errors_reach_the_pc_in_v2_only():
    wire = Wire()
    assert not wire.mcu.report_error("bad_shot")  # not negotiated: v1 has no error message
    wire.pc.start()
    wire.pump()
    exchange(wire)
    assert wire.mcu.report_error("bad_shot")
    wire.pump()
    assert wire.pc.board_error == "bad_shot" and wire.at_pc[-1].kind == "error"


# -- PC end: rate limits and noise -----------------------------------------------------------


def pc_end(**kw):
    written = []
    return PcLink(written.append, **kw), written


def test_requests_within_the_cooldown_are_one_request():
    pc, written = pc_end(request_cooldown_us=S)
    assert [m.kind for m in pc.receive(b"\x37", 0)] == ["request"]
    assert pc.receive(b"\x37", 600 * MS) == []  # the µC's resend after a lost receipt
    assert written.count(b"\xc8") == 2  # ... is receipted all the same
    assert [m.kind for m in pc.receive(b"\x37", 1100 * MS)] == ["request"]
    assert (pc.requests, pc.requests_merged) == (2, 1)


def test_a_flood_of_55_gives_bounded_requests_and_receipts():
    pc, written = pc_end()
    got = []
    for k in range(100):  # 100,000 bytes of 55 in 1,000-byte reads, 10 ms apart
        got += pc.receive(b"\x37" * 1000, k * 10 * MS)
    span_s = 1.0
    assert len(got) <= span_s / 1.0 + 1  # one request per 1 s cooldown
    assert written.count(b"\xc8") <= span_s / 0.25 + 1  # one receipt per 0.25 s
    assert pc.requests_merged == 100_000 - len(got)
    assert pc.noisy(span_s * S) and not pc.noisy(20 * S)  # a flood of 55s is noise too


def test_random_noise_gives_bounded_requests_and_a_noisy_warning():
    rng = random.Random(1)
    pc, written = pc_end()
    got = []
    for k in range(50):  # 5 s of noise, 1 kB every 0.1 s
        got += pc.receive(bytes(rng.randrange(256) for _ in range(1000)), k * 100 * MS)
    assert sum(m.kind == "request" for m in got) <= 6  # 5 s / 1 s cooldown, + 1
    assert len(written) <= 5 / 0.25 + 1 + 1  # receipts (+ none other: no hello was asked)
    assert pc.noisy(5 * S) and pc.status(5 * S)["garbage"] > 40_000
    assert not pc.noisy(20 * S)  # the warning clears once the noise has stopped


def test_stray_receipts_answer_nothing():
    pc, _ = pc_end()
    assert pc.receive(b"\xc8\xc8", 0) == [] and pc.stray_receipts == 2
    out = pc.send_shot(0.5, 0.5, 1.0, 1)
    assert [m.kind for m in pc.receive(b"\xc8", 0)] == ["receipt"] and out.receipted
    assert pc.receive(b"\xc8", 0) == [] and pc.stray_receipts == 3


def test_a_quiet_link_is_not_noisy():
    pc, _ = pc_end()
    pc.receive(b"\x01\x02\x03", 0)
    pc.receive(b"\x37", 0)
    pc.receive(b"\x37", 600 * MS)  # one resend after a lost receipt: not noise enough
    status = pc.status(S)
    assert status["garbage"] == 3 and status["requests_merged"] == 1
    assert status["noise_recent"] == 4 and not status["noisy"] and status["protocol"] == 1


@settings(max_examples=60, deadline=None)
@given(st.binary(min_size=1, max_size=2000), st.integers(0, 3))
def test_noise_in_v2_never_makes_a_request_or_a_shot(noise, phase):
    # Once v2 is agreed, noise on either side of the link gives nothing to either application.
    wire = Wire()
    wire.pc.start()
    wire.pump()
    exchange(wire)
    wire.at_pc.clear()
    wire.at_mcu.clear()
    cut = len(noise) * phase // 4
    wire.at_pc += wire.pc.receive(noise[:cut], wire.now)
    wire.at_mcu += wire.mcu.receive(noise[cut:], wire.now)
    wire.at_pc += wire.pc.receive(b"", wire.now + S)
    wire.at_mcu += wire.mcu.receive(b"", wire.now + S)
    assert wire.at_pc == [] and wire.at_mcu == []
