"""The byte protocol codec: exact bytes, the incremental parser, and its properties."""

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware import protocol
from firmware.protocol import FROM_MCU, FROM_PC, Parser, Shot, encode_shot


def test_one_byte_messages():
    # seed §9.1: request 55 = 0x37, receipt 200 = 0xc8
    assert protocol.REQUEST_BYTES == b"\x37"
    assert protocol.RECEIPT_BYTES == b"\xc8"
    assert (protocol.SHOT_REQUEST, protocol.RECEIPT, protocol.SHOT_HEADER) == (55, 200, 170)


def test_shot_frame_bytes_exact():
    # header 170 = 0xaa
    # x = 1.0   = 0x3ff0000000000000 → little-endian 00 00 00 00 00 00 f0 3f
    # y = 0.5   = 0x3fe0000000000000 → little-endian 00 00 00 00 00 00 e0 3f
    # angle = π = 0x400921fb54442d18 → little-endian 18 2d 44 54 fb 21 09 40
    # power 3   = 03
    expected = bytes.fromhex(
        "aa" + "000000000000f03f" + "000000000000e03f" + "182d4454fb210940" + "03"
    )
    assert encode_shot(1.0, 0.5, math.pi, 3) == expected
    assert len(expected) == protocol.SHOT_FRAME_LENGTH == 26


def test_shot_frame_negative_and_fraction():
    # x = -2.0   = 0xc000000000000000 → LE 00 00 00 00 00 00 00 c0
    # y = 0.25   = 0x3fd0000000000000 → LE 00 00 00 00 00 00 d0 3f
    # angle = 0  → eight zero bytes; power 1 = 01
    expected = bytes.fromhex(
        "aa" + "00000000000000c0" + "000000000000d03f" + "0000000000000000" + "01"
    )
    assert encode_shot(-2.0, 0.25, 0.0, 1) == expected


def test_decode_round_trip_and_rejects():
    frame = encode_shot(0.123456789, 0.9, 6.28, 2)
    assert protocol.decode_shot(frame) == Shot(0.123456789, 0.9, 6.28, 2)
    with pytest.raises(ValueError):
        protocol.decode_shot(frame[:-1])
    with pytest.raises(ValueError):
        protocol.decode_shot(b"\x00" + frame[1:])
    with pytest.raises(ValueError):
        encode_shot(0.0, 0.0, 0.0, 256)


def test_parser_messages_one_byte_at_a_time():
    frame = encode_shot(0.25, 0.75, 3.0, 3)
    stream = b"\x01\x37\xc8\x99" + frame + b"\x00\xc8"
    parser = Parser(FROM_PC)
    out = []
    for b in stream:
        out += parser.feed(bytes([b]))
    assert [m.kind for m in out] == ["receipt", "shot", "receipt"]  # 55 is garbage to the µC
    assert out[1] == Shot(0.25, 0.75, 3.0, 3)
    assert parser.garbage == 4  # 01, 37, 99, 00


def test_pc_parser_ignores_shot_headers():
    # The PC expects 55 and 200 only: a 170 is garbage and swallows nothing after it.
    assert [m.kind for m in Parser(FROM_MCU).feed(b"\xaa\x37\xaa\xc8")] == ["request", "receipt"]


def test_header_values_inside_floats_belong_to_the_frame():
    # x's bytes are all 200 (0xc8), y's all 55 (0x37), angle's all 170 (0xaa)
    raw = b"\xaa" + b"\xc8" * 8 + b"\x37" * 8 + b"\xaa" * 8 + b"\x02"
    out = Parser().feed(raw)
    assert len(out) == 1 and out[0].kind == "shot"
    assert out[0].to_bytes() == raw


def test_bad_frames_are_yielded_for_the_interpreter_to_reject():
    # Validation is the interpreter's: NaN and power 9 still come out as shots.
    frame = encode_shot(float("nan"), 0.5, 1.0, 9)
    (shot,) = Parser(FROM_PC).feed(frame)
    assert math.isnan(shot.x) and shot.power == 9


def test_stale_partial_frame_is_abandoned():
    frame = encode_shot(0.1, 0.2, 0.3, 1)
    parser = Parser(FROM_PC, frame_timeout_us=200_000)
    assert parser.feed(frame[:10], now_us=0) == []
    assert parser.in_frame
    assert parser.feed(frame, now_us=600_000) == [Shot(0.1, 0.2, 0.3, 1)]
    # without the timeout the resent frame would have completed the stale one
    other = Parser(FROM_PC)
    other.feed(frame[:10])
    assert other.feed(frame) != [Shot(0.1, 0.2, 0.3, 1)]


def test_parser_rejects_unknown_accept_byte():
    with pytest.raises(ValueError):
        Parser(accept=(55, 7))


# -- properties -----------------------------------------------------------------------------


def reference_messages(stream: bytes, accept=protocol.ANY) -> list:
    """The protocol's rules applied to a whole stream at once, the obvious way."""
    out, i = [], 0
    while i < len(stream):
        b = stream[i]
        if b == 170 and 170 in accept:
            if i + 26 > len(stream):
                break
            out.append(("shot", stream[i : i + 26]))
            i += 26
            continue
        if b in (55, 200) and b in accept:
            out.append(("request" if b == 55 else "receipt", None))
        i += 1
    return out


def as_tuples(messages):
    return [(m.kind, m.to_bytes() if m.kind == "shot" else None) for m in messages]


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    edges = [0, *points, len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:], strict=False)]


finite = st.floats(allow_nan=False, allow_infinity=False)
frames = st.builds(encode_shot, finite, finite, finite, st.integers(0, 255))
header_free = st.binary(max_size=40).map(lambda b: bytes(c for c in b if c != 170))
accepts = st.sampled_from([protocol.ANY, FROM_PC, FROM_MCU])


@settings(max_examples=300)
@given(st.binary(max_size=300), st.lists(st.integers(0, 400), max_size=20), accepts)
def test_any_stream_any_chunking_matches_the_rules(stream, cuts, accept):
    parser = Parser(accept)
    got = []
    for chunk in chunked(stream, cuts):
        got += parser.feed(chunk)  # never raises
    assert as_tuples(got) == reference_messages(stream, accept)
    for kind, frame in as_tuples(got):
        if kind == "shot":  # a shot is always 26 stream bytes starting with 170
            assert frame[0] == 170 and frame in stream and len(frame) == 26


@given(st.lists(st.tuples(header_free, frames), max_size=8), header_free, st.lists(st.integers()))
def test_every_frame_inside_header_free_garbage_is_found(parts, tail, cuts):
    stream = b"".join(g + f for g, f in parts) + tail
    parser = Parser(FROM_PC)
    got = []
    for chunk in chunked(stream, cuts):
        got += parser.feed(chunk)
    assert [m.to_bytes() for m in got if m.kind == "shot"] == [f for _, f in parts]
    receipts = sum(g.count(200) for g, _ in parts) + tail.count(200)
    assert sum(m.kind == "receipt" for m in got) == receipts


@given(st.binary(max_size=100), st.binary(min_size=25, max_size=60), frames)
def test_parser_resynchronises_after_any_garbage(garbage, filler, frame):
    # Whatever garbage did (even a stray 170), 25 header-free bytes later the parser is out of
    # any frame, and the next real frame is found.
    filler = bytes(b if b != 170 else 0 for b in filler)
    got = Parser(FROM_PC).feed(garbage + filler + frame)
    assert got and got[-1].kind == "shot" and got[-1].to_bytes() == frame


@given(st.binary(min_size=1, max_size=25), frames)
def test_parser_resynchronises_after_a_stalled_frame(partial, frame):
    parser = Parser(FROM_PC, frame_timeout_us=200_000)
    parser.feed(b"\xaa" + partial[:24], now_us=0)
    got = parser.feed(frame, now_us=500_000)
    assert [m.to_bytes() for m in got if m.kind == "shot"] == [frame]


@given(finite, finite, finite, st.integers(0, 255))
def test_encode_decode_exact(x, y, angle, power):
    frame = encode_shot(x, y, angle, power)
    assert frame == struct.pack("<Bddd", 170, x, y, angle) + bytes([power])
    assert protocol.decode_shot(frame) == Shot(x, y, angle, power)


@given(frames, st.data())
def test_a_bit_flip_in_a_seed_frame_is_caught_only_in_the_header(frame, data):
    # v1 has no checksum: a flip in the header loses the frame, a flip in the numbers gives a
    # different shot (for the interpreter to validate). Either way, after 25 header-free bytes
    # the parser is out of any frame and finds the next one.
    bit = data.draw(st.integers(0, 8 * len(frame) - 1))
    flipped = bytearray(frame)
    flipped[bit // 8] ^= 1 << (bit % 8)
    good = encode_shot(0.5, 0.5, 1.0, 2)
    got = Parser(FROM_PC).feed(bytes(flipped) + bytes(25) + good)
    shots = [m.to_bytes() for m in got if m.kind == "shot"]
    assert shots[-1] == good
    if bit < 8:
        assert bytes(flipped) not in shots
    else:
        assert shots[0] == bytes(flipped)


@given(frames, st.integers(1, 25), frames)
def test_a_truncated_seed_frame_is_dropped_after_the_frame_timeout(frame, cut, good):
    parser = Parser(FROM_PC, frame_timeout_us=200_000)
    assert parser.feed(frame[:cut], now_us=0) == []
    got = parser.feed(good, now_us=300_000)
    assert [m.to_bytes() for m in got] == [good]
