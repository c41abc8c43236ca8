"""Checks of the firmware run on real MicroPython (``run_checks.mjs`` loads this in Node.js).

Each ``check_*`` function asserts one behaviour of the protocol, the controller or the
interpreter on the simulated machine and a fake clock. The last line printed is one JSON object:
``{"implementation", "version", "passed", "failed": [[name, error], …], "step_rate"}`` —
``step_rate``: motor steps the controller issued per second of wall time on this interpreter.
It runs under CPython too (``python firmware/mpy/checks.py`` from the repository root).
"""

import json
import math
import sys
import time

from firmware import protocol, sim
from firmware.config import make_config
from firmware.motion import Move, rotation_delta

MS = 1000  # µs
S = 1000000  # µs


def _ticks_ms():
    if hasattr(time, "ticks_ms"):
        return time.ticks_ms()
    return int(time.time() * 1000)


def check_protocol_bytes():
    # 170 = 0xaa; 1.0 = 3ff0000000000000, LE 00..00 f0 3f; 0.5 = 3fe0..., LE .. e0 3f;
    # pi = 400921fb54442d18, LE 18 2d 44 54 fb 21 09 40; power 2 = 02.
    frame = protocol.encode_shot(1.0, 0.5, math.pi, 2)
    expected = (
        b"\xaa"
        + b"\x00\x00\x00\x00\x00\x00\xf0\x3f"
        + b"\x00\x00\x00\x00\x00\x00\xe0\x3f"
        + b"\x18\x2d\x44\x54\xfb\x21\x09\x40"
        + b"\x02"
    )
    assert frame == expected, frame
    assert len(frame) == 26
    assert protocol.REQUEST_BYTES == b"\x37" and protocol.RECEIPT_BYTES == b"\xc8"


def check_parser_chunks_and_garbage():
    frame = protocol.encode_shot(0.25, 0.75, 3.0, 3)
    stream = b"\x01\x37\xc8\x99" + frame + b"\x00\xc8"
    parser = protocol.Parser(protocol.FROM_PC)
    out = []
    for b in stream:  # one byte at a time
        out.extend(parser.feed(bytes([b])))
    kinds = [m.kind for m in out]
    assert kinds == ["receipt", "shot", "receipt"], kinds  # 55 is garbage to the µC
    assert out[1] == protocol.Shot(0.25, 0.75, 3.0, 3)
    # 200 and 55 inside a frame's floats belong to the frame.
    x = protocol.decode_shot(b"\xaa" + b"\xc8" * 8 + b"\x37" * 8 + bytes(8) + b"\x01").x
    inner = protocol.encode_shot(x, 0.0, 0.0, 1)
    got = protocol.Parser(protocol.FROM_PC).feed(inner)
    assert len(got) == 1 and got[0].kind == "shot", got


def check_parser_frame_timeout():
    frame = protocol.encode_shot(0.1, 0.2, 0.3, 1)
    parser = protocol.Parser(protocol.FROM_PC, frame_timeout_us=200 * MS)
    assert parser.feed(frame[:10], now_us=0) == []
    got = parser.feed(frame, now_us=600 * MS)  # the stale partial frame is dropped first
    assert got == [protocol.Shot(0.1, 0.2, 0.3, 1)], got


def check_shot_executes():
    pc = sim.ScriptedPC(shot=protocol.Shot(1.2, 0.6, math.pi / 2, 2))
    c, machine, link, clock = sim.build(peer=pc)
    c.start()
    machine.press("shot")
    assert c.run_until(lambda: len(machine.strikes()) == 1 and c.mode == "idle", 20 * S)
    x, y, angle = machine.pose()
    assert abs(x - 1.2) < 1e-4 and abs(y - 0.6) < 1e-4 and abs(angle - math.pi / 2) < 1e-3
    assert machine.strikes()[0][1] == 70 * MS  # power 2
    assert pc.receipts == 1 and link.sent().count(b"\x37") == 1
    assert not machine.crashes()


def check_five_requests_then_error():
    pc = sim.ScriptedPC(drop_receipts=99)
    c, machine, link, clock = sim.build(peer=pc)
    c.start()
    t0 = clock.now_us()
    machine.press("shot")
    assert c.run_until(lambda: c.mode == "error", 10 * S)
    sends = [t for t, d in link.written if d == b"\x37"]
    assert len(sends) == 5, sends
    for i in range(1, len(sends)):
        assert abs((sends[i] - sends[i - 1]) - 500 * MS) <= 3 * MS, sends
    assert sends[-1] - t0 < 2200 * MS
    assert machine.error_led.level == 1


def check_cancel_mid_motion():
    c, machine, link, clock = sim.build()
    c.start()
    machine.press("move")  # from home (0, 0) the far park is (1.848, 0.921)
    press_at = clock.now_us() + 1500 * MS  # the move runs blocking: schedule cancel first
    machine.press("cancel", at_us=press_at)
    assert c.run_until(lambda: c.mode == "cooldown", 10 * S)
    late = [
        t for t, n, v in machine.recording.entries if n.startswith("step_") and v and t > press_at
    ]
    assert len(late) <= 1, late
    assert list(machine.steps()) == list(c.machine.steps)
    x, y, _ = machine.pose()
    assert 0.05 < x < 1.8, x
    # Cooldown: a move pressed now is ignored; after it, a move is accepted.
    machine.press("move")
    c.run_for(300 * MS)
    assert c.mode == "cooldown"
    assert c.run_until(lambda: c.mode == "idle", 2 * S)


def check_simultaneous_presses():
    c, machine, link, clock = sim.build()
    c.start()
    machine.press("move")
    machine.press("shot")
    c.run_for(500 * MS)
    assert c.mode == "idle" and link.sent(hellos=False) == b""
    machine.press("move")
    machine.press("stop2")
    c.run_for(100 * MS)
    assert c.mode == "cooldown"


def check_shot_after_cancel_ignored():
    pc = sim.ScriptedPC(shot=protocol.Shot(0.5, 0.5, 1.0, 1), shot_delay_us=2 * S)
    c, machine, link, clock = sim.build(peer=pc)
    c.start()
    machine.press("shot")
    assert c.run_until(lambda: c.mode == "awaiting_shot", S)
    machine.press("cancel")
    c.run_for(4 * S)
    assert pc.receipts == 1  # the shot was receipted ...
    assert machine.strikes() == [] and machine.steps() == (0, 0, 0)  # ... and ignored


def check_interpreter_validation():
    bad = [
        protocol.Shot(float("nan"), 0.5, 1.0, 1),
        protocol.Shot(0.5, float("inf"), 1.0, 1),
        protocol.Shot(2.5, 0.5, 1.0, 1),
        protocol.Shot(0.5, -0.01, 1.0, 1),
        protocol.Shot(0.5, 0.5, 2 * math.pi, 1),
        protocol.Shot(0.5, 0.5, -0.1, 1),
        protocol.Shot(0.5, 0.5, 1.0, 0),
        protocol.Shot(0.5, 0.5, 1.0, 4),
    ]
    for shot in bad:
        c, machine, link, clock = sim.build(peer=sim.ScriptedPC(shot=shot))
        c.start()
        machine.press("shot")
        assert c.run_until(lambda c=c: c.mode == "error", 5 * S), shot
        c.run_for(200 * MS)
        assert machine.strikes() == [] and machine.steps() == (0, 0, 0), shot
        assert c.last_error["code"] == "bad_shot"
    assert rotation_delta(0, 3300, 6400) == -3100
    assert rotation_delta(6300, 100, 6400) == 200
    assert abs(rotation_delta(0, 3200, 6400)) == 3200


def check_motion_profile():
    config = make_config()
    move = Move((18480, 9210, -3200), config.max_rate, config.max_accel)
    rates = move.peak_rates()
    for i in range(3):
        assert rates[i] <= config.max_rate[i] * (1 + 1e-9), rates
    schedule = list(move.schedule())
    assert len(schedule) == 18480 + 9210 + 3200
    times = [t for t, _, _ in schedule]
    assert times == sorted(times)
    assert abs(times[-1] / 1e6 - move.duration) < 0.01
    short = Move((10, 0, 0), config.max_rate, config.max_accel)  # triangular: never at full speed
    assert short.profile.v < config.max_rate[0] / 10


def check_board_binding():
    class FakePin:
        OUT = 1
        IN = 0
        PULL_UP = 2

        def __init__(self, number, mode=0, pull=None, value=None):
            self.number = number
            self.level = 1 if mode == 0 else 0

        def value(self, v=None):
            if v is None:
                return self.level
            self.level = v

    class FakeUART:
        def __init__(self, uart_id, baudrate=0, bits=8, parity=None, stop=1, rxbuf=0):
            self.baudrate = baudrate
            self.rxbuf = rxbuf

        def any(self):
            return 0

        def read(self, n=-1):
            return None

        def write(self, data):
            return len(data)

    class FakeMachine:
        Pin = FakePin
        UART = FakeUART

    from firmware import main

    controller = main.build(FakeMachine())
    assert controller.comm.uart.baudrate == 115200 and controller.comm.uart.rxbuf >= 256
    assert len(controller.monitor.home_pins) == 3


class _Lcg:
    """Deterministic pseudo-random bytes (no dependence on a port's ``random`` module)."""

    def __init__(self, seed):
        self.state = seed

    def byte(self):
        self.state = (self.state * 1103515245 + 12345) & 0x7FFFFFFF
        return (self.state >> 16) & 0xFF

    def bytes(self, n):
        return bytes(self.byte() for _ in range(n))


def _v2_parser(accept):
    parser = protocol.Parser(accept, v2=True)
    parser.v1 = False
    return parser


def check_v2_frame_bytes():
    assert protocol.crc16(b"123456789") == 0x29B1
    crc = protocol.crc16(bytes([7, 5, 2]))
    assert protocol.encode_request(5) == bytes([0x7E, 7, 5, 2, crc >> 8, crc & 0xFF, 0x7F])
    assert protocol.encode_hello(False) == bytes.fromhex("7e0b00015042020070247f")
    assert protocol.encode_hello(True) == bytes.fromhex("7e0b00015042020160057f")
    frame = protocol.encode_shot_v2(9, 1.0, 0.5, math.pi, 2)
    assert len(frame) == 32 and frame[4:12] == b"\x00\x00\x00\x00\x00\x00\xf0\x3f"
    (shot,) = protocol.Parser(protocol.FROM_PC, v2=True).feed(frame)
    assert shot == protocol.Shot(1.0, 0.5, math.pi, 2, seq=9) and shot.version == 2
    for heard in (False, True):  # garbage to a seed end
        assert protocol.Parser(protocol.FROM_MCU).feed(protocol.encode_hello(heard)) == []


def check_v2_parser_noise_flips_truncation():
    rng = _Lcg(12345)
    parser = _v2_parser(protocol.ANY)
    for _ in range(20):
        assert parser.feed(rng.bytes(500), now_us=0) == []
    assert parser.feed(b"", now_us=10 * S) == [] and not parser.in_frame
    frame = protocol.encode_shot_v2(3, 0.4, 0.3, 1.5, 2)
    good = protocol.encode_receipt(77)
    for bit in range(8 * len(frame)):  # every single-bit flip is caught, and resync follows
        flipped = bytearray(frame)
        flipped[bit // 8] ^= 1 << (bit % 8)
        p = _v2_parser(protocol.ANY)
        got = p.feed(bytes(flipped) + good, now_us=0) + p.feed(b"", now_us=S)
        assert [m.kind for m in got] == ["receipt"] and got[0].seq == 77, (bit, got)
    for cut in range(1, len(frame)):  # truncated, then the next frame after the timeout
        p = _v2_parser(protocol.FROM_PC)
        assert p.feed(frame[:cut], now_us=0) == []
        got = p.feed(good, now_us=500 * MS)
        assert len(got) == 1 and got[0].seq == 77, cut
    stream = b""
    frames = []
    for k in range(20):  # interleaved with garbage (START bytes included)
        f = protocol.encode_shot_v2(k, k * 0.01, 0.5, 1.0, 1)
        frames.append(f)
        stream += rng.bytes(k) + b"\x7e" + f
    p = _v2_parser(protocol.FROM_PC)
    got = []
    for i in range(0, len(stream), 7):
        got += p.feed(stream[i : i + 7], now_us=0)
    got += p.feed(b"", now_us=S)
    assert [m.to_bytes() for m in got] == frames


def check_v2_negotiated_shot():
    pc = sim.ScriptedPC(shot=protocol.Shot(1.2, 0.6, math.pi / 2, 2), v2=True)
    c, machine, link, clock = sim.build(peer=pc)
    c.start()
    c.run_for(100 * MS)
    assert c.comm.link.version == 2
    machine.press("shot")
    assert c.run_until(lambda: len(machine.strikes()) == 1 and c.mode == "idle", 20 * S)
    assert c.comm.link.agreed and pc.pc.agreed and pc.receipts == 1
    assert b"\x37" not in link.sent(hellos=False)


def check_v2_board_with_seed_pc_and_seed_board_with_v2_pc():
    for board, pc_v2 in ((2, False), (1, True)):
        pc = sim.ScriptedPC(shot=protocol.Shot(0.5, 0.5, 1.0, 1), v2=pc_v2)
        c, machine, link, clock = sim.build(config=make_config({"protocol": board}), peer=pc)
        c.start()
        c.run_for(100 * MS)
        machine.press("shot")
        done = lambda c=c, m=machine: len(m.strikes()) == 1 and c.mode == "idle"  # noqa: E731
        assert c.run_until(done, 20 * S)
        assert link.sent(hellos=False) == b"\x37\xc8", (board, link.sent())


def check_v2_duplicate_and_noise():
    pc = sim.ScriptedPC(v2=True)
    c, machine, link, clock = sim.build(peer=pc)
    c.start()
    c.run_for(100 * MS)
    machine.press("shot")
    assert c.run_until(lambda: c.mode == "awaiting_shot", S)
    link.deliver(_Lcg(99).bytes(3000) + protocol.encode_shot(0.5, 0.5, 1.0, 1) * 5)
    c.run_for(500 * MS)
    assert c.mode == "awaiting_shot" and machine.strikes() == []
    frame = protocol.encode_shot_v2(40, 0.4, 0.4, 1.0, 1)
    link.deliver(frame)
    link.deliver(frame, clock.now_us() + 600 * MS)
    assert c.run_until(lambda: len(machine.strikes()) == 1 and c.mode == "idle", 20 * S)
    c.run_for(S)
    assert len(machine.strikes()) == 1 and c.comm.link.duplicates == 1


def check_v2_stop_mid_motion_and_while_awaiting():
    stop = protocol.encode_stop(33)
    assert protocol.Parser(protocol.FROM_MCU, v2=True).feed(stop) == []  # not for the PC
    assert protocol.Parser(protocol.FROM_PC).feed(stop) == []  # garbage to a seed board
    c, machine, link, clock = sim.build()
    c.start()
    machine.press("move")
    sent_at = clock.now_us() + 1500 * MS
    link.deliver(stop, sent_at)  # mid-motion: no more than a comm period of steps after it
    assert c.run_until(lambda: c.mode == "cooldown", 10 * S)
    late = [
        t
        for t, n, v in machine.recording.entries
        if n.startswith("step_") and v and t > sent_at + c.config.comm_period_us
    ]
    assert len(late) <= 1, late
    assert protocol.encode_receipt(33) in link.sent(hellos=False)
    assert c.comm.parser.v1  # a stop agrees nothing: the seed's bytes are still read
    pc = sim.ScriptedPC(shot=protocol.Shot(0.5, 0.5, 1.0, 1), shot_delay_us=2 * S)
    c, machine, link, clock = sim.build(peer=pc)
    c.start()
    machine.press("shot")
    assert c.run_until(lambda: c.mode == "awaiting_shot", S)
    link.deliver(protocol.encode_stop(34))
    c.run_for(4 * S)
    assert machine.strikes() == [] and machine.steps() == (0, 0, 0)  # the late shot ignored


def check_pc_probes_a_board_that_went_seed_only():
    from firmware.link import ROLE_MCU, Link, PcLink

    to_board = []
    pc = PcLink(to_board.append)
    board = Link(ROLE_MCU, pc.receive)
    pc.start()
    board.receive(b"".join(to_board), 0)  # hello → the board answers, the PC answers back
    board.request()  # v2 data: the PC agrees
    assert pc.agreed and pc.requests == 1
    pc.receive(b"\x37", 2 * S)  # a seed 55 now: dropped, so the PC probes
    assert pc.probes == 1 and pc.requests == 1
    assert [m.kind for m in pc.receive(b"\x37", 3 * S)] == ["request"]  # unanswered: v1 again
    assert pc.fallbacks == 1 and pc.version == 1


def check_pc_link_rate_limits():
    from firmware.link import PcLink

    written = []
    pc = PcLink(written.append)
    got = []
    for k in range(100):  # 100,000 bytes of 55 over one second
        got += pc.receive(b"\x37" * 1000, k * 10 * MS)
    assert len(got) <= 2 and written.count(b"\xc8") <= 5, (len(got), len(written))
    assert pc.noisy(S) and pc.requests_merged == 100000 - len(got)
    assert not pc.noisy(20 * S)  # the warning clears once the noise has stopped
    pc.receive(_Lcg(5).bytes(2000), 20 * S)
    assert pc.noisy(20 * S) and pc.status(20 * S)["garbage"] > 1000


def measure_step_rate():
    config = make_config({"park_positions": ((0.0, 0.0), (0.4, 0.2))})  # a 6000-step move
    c, machine, link, clock = sim.build(config=config)
    c.start()
    machine.press("move")
    start = _ticks_ms()
    c.run_for(100 * MS)  # the whole move happens inside this
    elapsed = max(1, _ticks_ms() - start) / 1000
    return (machine.x.steps_made + machine.y.steps_made + machine.rotation.steps_made) / elapsed


def main():
    checks = [(name, fn) for name, fn in sorted(globals().items()) if name.startswith("check_")]
    passed = 0
    failed = []
    for name, fn in checks:
        try:
            fn()
            passed += 1
            print("ok   " + name)
        except Exception as exc:
            failed.append([name, repr(exc)])
            print("FAIL " + name + ": " + repr(exc))
            if hasattr(sys, "print_exception"):
                sys.print_exception(exc)
    try:
        rate = measure_step_rate()
    except Exception as exc:
        failed.append(["measure_step_rate", repr(exc)])
        rate = 0
    version = sys.implementation.version
    print(
        json.dumps(
            {
                "implementation": sys.implementation.name,
                "version": ".".join(str(v) for v in version[:3]),
                "passed": passed,
                "failed": failed,
                "step_rate": round(rate),
            }
        )
    )
    return not failed


if __name__ == "__main__":
    main()
