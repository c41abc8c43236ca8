"""Protocol v2 frames: exact bytes, round trips, and fuzzing of the parser (random bytes,
truncation, bit flips, interleaving with garbage and with v1 messages)."""

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware import protocol
from firmware.protocol import (
    ANY,
    FROM_MCU,
    FROM_PC,
    ErrorReport,
    Hello,
    Parser,
    Shot,
    Signal,
    encode_error,
    encode_frame,
    encode_hello,
    encode_receipt,
    encode_request,
    encode_shot_v2,
)

LATER_US = 10_000_000  # far past any frame timeout


def v2_parser(accept=ANY, v1=False):
    parser = Parser(accept, v2=True)
    parser.v1 = v1
    return parser


def test_crc16_is_ccitt_false():
    assert protocol.crc16(b"123456789") == 0x29B1  # the catalogue check value
    assert protocol.crc16(b"") == 0xFFFF
    assert protocol.crc16(b"x123456789y", 1, 10) == 0x29B1


def test_request_frame_bytes_exact():
    # START 7e, LEN 07, SEQ 05, TYPE 02, CRC of 07 05 02, END 7f
    crc = protocol.crc16(bytes([7, 5, 2]))
    assert encode_request(5) == bytes([0x7E, 7, 5, 2, crc >> 8, crc & 0xFF, 0x7F])


def test_shot_frame_layout():
    frame = encode_shot_v2(9, 1.0, 0.5, 3.0, 2)
    assert len(frame) == 32 and frame[:4] == bytes([0x7E, 32, 9, 4]) and frame[-1] == 0x7F
    assert frame[4:29] == struct.pack("<dddB", 1.0, 0.5, 3.0, 2)
    assert (frame[29] << 8) | frame[30] == protocol.crc16(frame[1:29])


def test_hello_frames_are_garbage_to_a_seed_peer():
    assert encode_hello(True, probe=True).hex() == "7e0b00015042020340477f"
    for heard in (False, True):
        hello = encode_hello(heard)
        assert hello.hex() == ("7e0b00015042020" + ("160057f" if heard else "070247f"))
        probe = encode_hello(heard, probe=True)
        assert Parser(ANY, v2=True).feed(probe) == [Hello(2, heard, probe=True)]
        assert protocol.clean_for_v1(probe)
        assert protocol.clean_for_v1(hello)
        for accept in (FROM_PC, FROM_MCU):
            seed = Parser(accept)  # a v1-only end
            assert seed.feed(hello) == [] and seed.garbage == len(hello)


def test_every_message_round_trips():
    stream = (
        encode_hello(False)
        + encode_request(1)
        + encode_receipt(2)
        + encode_shot_v2(3, 0.25, 0.75, 6.0, 3)
        + encode_error(4, "bad_shot")
        + encode_hello(True)
    )
    assert Parser(ANY, v2=True).feed(stream) == [
        Hello(2, False),
        Signal("request", 55, 1, 2),
        Signal("receipt", 200, 2, 2),
        Shot(0.25, 0.75, 6.0, 3, seq=3),
        ErrorReport("bad_shot", 4),
        Hello(2, True),
    ]


def test_each_end_takes_only_its_own_types():
    pc_bound = encode_request(1) + encode_error(2, "no_shot")
    mcu = Parser(FROM_PC, v2=True)
    assert mcu.feed(pc_bound + encode_receipt(7)) == [Signal("receipt", 200, 7, 2)]
    assert mcu.garbage == len(pc_bound)
    pc = Parser(FROM_MCU, v2=True)
    assert pc.feed(encode_shot_v2(1, 0.1, 0.1, 0.1, 1)) == []


def test_bad_inputs_to_the_encoders():
    with pytest.raises(ValueError):
        encode_frame(4, 1, bytes(58))  # 65 bytes
    with pytest.raises(ValueError):
        encode_frame(4, 256)
    with pytest.raises(ValueError):
        encode_shot_v2(1, 0.0, 0.0, 0.0, 300)
    assert encode_error(1, "no_such_code")[4] == 0  # "other"


def test_v1_off_makes_seed_bytes_garbage():  # until a hello heard = 0 turns it on again
    parser = v2_parser(FROM_PC)
    seed = b"\xc8" + protocol.encode_shot(0.5, 0.5, 1.0, 1) + b"\x37"
    assert parser.feed(seed) == [] and parser.garbage == len(seed)


def test_a_candidate_swallowing_a_real_frame_gives_it_back():
    # A stray START with a plausible LEN in front of a real frame: the candidate fails its CRC
    # and the scan restarts one byte later, finding the real frame.
    real = encode_shot_v2(1, 0.5, 0.5, 1.0, 1)
    got = v2_parser(FROM_PC).feed(b"\x7e\x20" + real)
    assert got == [Shot(0.5, 0.5, 1.0, 1, seq=1)]


def test_a_stalled_candidate_expires_and_what_it_held_is_rescanned():
    parser = v2_parser(FROM_PC)
    real = encode_receipt(3)
    assert parser.feed(b"\x7e\x40" + real, now_us=0) == []  # LEN 64: waits for 64 bytes
    assert parser.in_frame
    assert parser.feed(b"", now_us=300_000) == [Signal("receipt", 200, 3, 2)]
    assert not parser.in_frame


def test_expiry_counts_from_the_arrival_of_the_first_byte():
    parser = v2_parser(FROM_PC)
    frame = encode_shot_v2(1, 0.5, 0.5, 1.0, 1)
    parser.feed(frame[:10], now_us=0)
    assert parser.feed(frame[10:], now_us=150_000) == [Shot(0.5, 0.5, 1.0, 1, seq=1)]
    parser.feed(frame[:10], now_us=1_000_000)
    assert parser.feed(frame[10:], now_us=1_250_000) == []  # the first part was too old


# -- properties ------------------------------------------------------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False)
seqs = st.integers(0, 255)
v2_frames = st.one_of(
    st.builds(encode_request, seqs),
    st.builds(encode_receipt, seqs),
    st.builds(encode_shot_v2, seqs, finite, finite, finite, st.integers(0, 255)),
    st.builds(encode_error, seqs, st.sampled_from(protocol.ERROR_CODES)),
    st.builds(encode_hello, st.booleans()),
)
# Garbage for the framing tests: no seed message bytes (a hello with heard = 0 turns v1 on,
# and then 55, 170 and 200 are messages again: that is tested apart).
seedless = st.binary(max_size=30).map(lambda b: bytes(c for c in b if c not in (55, 170, 200)))
start_free = seedless.map(lambda b: bytes(c for c in b if c != 0x7E))


def chunked(data, cuts):
    points = sorted({c % (len(data) + 1) for c in cuts})
    edges = [0, *points, len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:], strict=False)]


def feed_all(parser, stream, cuts, flush=True):
    got = []
    for chunk in chunked(stream, cuts):
        got += parser.feed(chunk, now_us=0)
    if flush:
        got += parser.feed(b"", now_us=LATER_US)
    return got


def wire(message):
    """The v2 frame of a parsed message (to compare with what was sent)."""
    if message.kind == "hello":
        return encode_hello(message.heard)
    if message.kind == "request":
        return encode_request(message.seq)
    if message.kind == "receipt":
        return encode_receipt(message.seq)
    if message.kind == "error":
        return encode_error(message.seq, message.code)
    return message.to_bytes()


@given(st.lists(v2_frames, max_size=8), st.lists(st.integers(0, 600), max_size=20))
def test_frames_round_trip_any_chunking(frames, cuts):
    got = feed_all(v2_parser(ANY), b"".join(frames), cuts, flush=False)
    assert [wire(m) for m in got] == frames


@settings(max_examples=300)
@given(st.binary(max_size=400), st.lists(st.integers(0, 400), max_size=10))
def test_random_bytes_never_make_a_message_in_v2(stream, cuts):
    # With v1 off, only a CRC-valid frame is a message: random bytes make none (each START
    # byte passes LEN, END, CRC, TYPE and payload checks with probability < 2^-16).
    parser = v2_parser(ANY)
    assert feed_all(parser, stream, cuts) == []
    assert parser.garbage == len(stream) and not parser.in_frame


@given(st.binary(max_size=200))
def test_random_bytes_with_start_bytes_never_make_a_message(noise):
    # The worst case for the framing: every other byte a START.
    stream = bytes(b for c in noise for b in (0x7E, c))
    assert feed_all(v2_parser(ANY), stream, []) == []


@given(v2_frames, st.data())
def test_any_bit_flip_is_caught_and_the_next_frame_found(frame, data):
    bit = data.draw(st.integers(0, 8 * len(frame) - 1))
    flipped = bytearray(frame)
    flipped[bit // 8] ^= 1 << (bit % 8)
    good = encode_receipt(77)
    got = feed_all(v2_parser(ANY), bytes(flipped) + good, [])
    assert got == [Signal("receipt", 200, 77, 2)]


@given(v2_frames, st.data())
def test_two_bit_flips_are_caught(frame, data):
    bits = data.draw(st.lists(st.integers(0, 8 * len(frame) - 1), min_size=2, max_size=2))
    flipped = bytearray(frame)
    for bit in bits:
        flipped[bit // 8] ^= 1 << (bit % 8)
    got = feed_all(v2_parser(ANY), bytes(flipped), [])
    assert [wire(m) for m in got] in ([], [frame])  # [frame] when both flips hit one bit


@given(v2_frames, st.data())
def test_a_truncated_frame_is_dropped_and_the_next_one_found(frame, data):
    cut = data.draw(st.integers(1, len(frame) - 1))
    good = encode_request(9)
    parser = v2_parser(ANY)
    assert parser.feed(frame[:cut], now_us=0) == []
    assert parser.feed(good, now_us=500_000) == [Signal("request", 55, 9, 2)]


@settings(max_examples=200)
@given(
    st.lists(st.tuples(seedless, v2_frames), max_size=6),
    seedless,
    st.lists(st.integers(0, 600), max_size=20),
)
def test_every_frame_among_any_garbage_is_found(parts, tail, cuts):
    # Garbage with START bytes in it may hide a frame inside a bogus candidate for a while,
    # but never loses it: once the stalled candidates expire, every frame comes out, in order.
    stream = b"".join(g + f for g, f in parts) + tail
    got = feed_all(v2_parser(ANY), stream, cuts)
    assert [wire(m) for m in got] == [f for _, f in parts]


@given(st.lists(st.tuples(start_free, v2_frames), max_size=6), st.lists(st.integers(0, 600)))
def test_frames_in_start_free_garbage_come_out_at_once(parts, cuts):
    stream = b"".join(g + f for g, f in parts)
    got = feed_all(v2_parser(ANY), stream, cuts, flush=False)
    assert [wire(m) for m in got] == [f for _, f in parts]


v1_messages = st.one_of(
    st.just(protocol.REQUEST_BYTES),
    st.just(protocol.RECEIPT_BYTES),
    st.builds(protocol.encode_shot, finite, finite, finite, st.integers(0, 255)),
)


def wire_any(message):
    if message.version == 1:
        if message.kind == "shot":
            return message.to_bytes()
        return protocol.REQUEST_BYTES if message.kind == "request" else protocol.RECEIPT_BYTES
    return wire(message)


@given(st.lists(st.one_of(v1_messages, v2_frames), max_size=10), st.lists(st.integers()))
def test_v1_and_v2_interleaved_come_out_by_the_mode_rules(messages, cuts):
    # A v1 frame's bytes and a v2 frame's bytes are each the frame's, whatever their values.
    # Seed messages count until a v2 data frame arrives, and again after a hello heard = 0.
    expected, v1 = [], True
    for m in messages:
        if m[0] == 0x7E:
            expected.append(m)
            if m[3] != protocol.TYPE_HELLO:
                v1 = False
            elif not m[-4] & protocol.HELLO_HEARD:
                v1 = True
        elif v1:
            expected.append(m)
        elif m[0] == protocol.SHOT_HEADER:
            break  # garbage now: its float bytes are read as bytes outside any frame
    parser = Parser(ANY, v2=True)
    got = feed_all(parser, b"".join(messages), cuts, flush=False)
    assert [wire_any(m) for m in got][: len(expected)] == expected


def test_mode_changes_apply_within_one_chunk():
    # A restarted board's hello and its seed request arrive in one read: the request counts.
    parser = Parser(FROM_MCU, v2=True)
    parser.v1 = False
    got = parser.feed(encode_hello(False) + protocol.REQUEST_BYTES)
    assert [m.kind for m in got] == ["hello", "request"] and parser.v1
    got = parser.feed(encode_request(4) + protocol.REQUEST_BYTES)  # v2 data: v1 off at once
    assert [m.kind for m in got] == ["request"] and not parser.v1


@given(st.binary(max_size=300))
def test_a_v2_parser_with_v1_on_reads_seed_streams_like_the_seed_parser(stream):
    stream = bytes(b for b in stream if b != 0x7E)  # no v2 frame can start
    seed = Parser(FROM_PC).feed(stream)
    both = Parser(FROM_PC, v2=True).feed(stream)
    assert [wire_any(m) for m in both] == [wire_any(m) for m in seed]
