"""The µC program over protocol v2 (and with seed peers) on the simulated machine: negotiation at
power-on, shots in v2, resent frames, noise, error reports."""

import math
import random

import pytest

from firmware import protocol, sim
from firmware.config import make_config

MS = 1000
S = 1_000_000
POSITION_TOLERANCE_M = 1e-4


class Rig:
    def __init__(self, pc, config=None):
        self.events = []
        self.pc = pc
        self.c, self.machine, self.link, self.clock = sim.build(
            config=config, peer=pc, emit=lambda k, d: self.events.append((k, dict(d)))
        )
        self.c.start()

    def kinds(self, kind):
        return [d for k, d in self.events if k == kind]

    def run_until(self, done, seconds=30):
        assert self.c.run_until(done, int(seconds * S)), f"timed out in {self.c.mode}"

    def wait_state(self, state, seconds=5):
        self.run_until(lambda: self.c.mode == state, seconds)


def test_v2_board_and_v2_pc_take_a_shot_in_v2():
    pc = sim.ScriptedPC(shot=protocol.Shot(1.2, 0.6, math.pi / 2, 3), v2=True)
    rig = Rig(pc)
    rig.c.run_for(100 * MS)  # the hellos cross at power-on
    assert {"protocol": 2} in [{"protocol": d["protocol"]} for d in rig.kinds("link")]
    rig.machine.press("shot")
    rig.run_until(lambda: rig.machine.strikes() and rig.c.mode == "idle")
    x, y, _ = rig.machine.pose()
    assert abs(x - 1.2) < POSITION_TOLERANCE_M and abs(y - 0.6) < POSITION_TOLERANCE_M
    sent = [d for d in rig.kinds("sent") if d["message"] in ("request", "receipt")]
    assert [(d["message"], d["protocol"]) for d in sent] == [("request", 2), ("receipt", 2)]
    assert rig.c.comm.link.agreed and pc.pc.agreed
    assert b"\x37" not in rig.link.sent(hellos=False)  # the board's frames avoid seed bytes


@pytest.mark.parametrize("board, pc_v2", [(1, True), (2, False), (1, False)])
def test_a_seed_end_on_either_side_gives_a_seed_link(board, pc_v2):
    pc = sim.ScriptedPC(shot=protocol.Shot(0.5, 0.5, 1.0, 2), v2=pc_v2)
    rig = Rig(pc, make_config({"protocol": board}))
    rig.c.run_for(100 * MS)
    rig.machine.press("shot")
    rig.run_until(lambda: rig.machine.strikes() and rig.c.mode == "idle")
    assert rig.link.sent(hellos=False) == b"\x37\xc8"  # the seed's bytes exactly
    assert all(d.get("protocol", 1) == 1 for d in rig.kinds("sent"))


def negotiated(shot=None, **kw):
    pc = sim.ScriptedPC(shot=shot, v2=True, **kw)
    rig = Rig(pc)
    rig.c.run_for(100 * MS)
    assert rig.c.comm.link.version == 2
    return rig, pc


def test_a_resent_v2_shot_is_receipted_twice_and_struck_once():
    rig, pc = negotiated()
    rig.machine.press("shot")
    rig.wait_state("awaiting_shot")
    frame = protocol.encode_shot_v2(40, 0.4, 0.4, 1.0, 1)
    rig.link.deliver(frame)
    rig.link.deliver(frame, rig.clock.now_us() + 600 * MS)  # during the motion
    rig.run_until(lambda: rig.machine.strikes() and rig.c.mode == "idle")
    rig.c.run_for(2 * S)
    assert len(rig.machine.strikes()) == 1
    receipts = [d for _, d in rig.link.written if d == protocol.encode_receipt(40)]
    assert len(receipts) == 2 and rig.c.comm.link.duplicates == 1
    assert rig.kinds("shot_ignored") == []  # the resend never reached the controller


def test_noise_never_makes_a_shot_once_v2_is_agreed():
    rig, pc = negotiated(shot=protocol.Shot(0.7, 0.3, 2.0, 2), shot_delay_us=3 * S)
    rig.machine.press("shot")
    rig.wait_state("awaiting_shot")  # a v2 receipt came: v1 is off
    rng = random.Random(7)
    noise = bytes(rng.randrange(256) for _ in range(20_000))
    seed_shots = protocol.encode_shot(0.5, 0.5, 1.0, 1) * 20  # even well-formed seed frames
    rig.link.deliver(noise + seed_shots + b"\xc8" * 100)
    rig.c.run_for(2 * S)
    assert rig.c.mode == "awaiting_shot" and rig.machine.strikes() == []
    rig.run_until(lambda: rig.machine.strikes() and rig.c.mode == "idle")  # the real one
    (executed,) = rig.kinds("shot_executed")
    assert (executed["x"], executed["y"]) == (0.7, 0.3)
    garbage = [d["garbage"] for d in rig.kinds("link") if "garbage" in d]
    assert garbage and garbage[-1] >= len(noise) // 2  # counted, reported at most once a second
    assert len(garbage) <= 5


def test_a_receipt_with_another_number_does_not_answer_the_request():
    rig, pc = negotiated(drop_receipts=99)
    rig.machine.press("shot")
    rig.run_until(lambda: rig.c.mode == "requesting")
    rig.link.deliver(protocol.encode_receipt(250))  # not the request's number
    rig.c.run_for(300 * MS)
    assert rig.c.mode == "requesting"
    ignored = [d for d in rig.kinds("received") if d.get("ignored")]
    assert len(ignored) == 1


def test_a_bad_shot_is_reported_to_the_pc_in_v2():
    rig, pc = negotiated(shot=protocol.Shot(5.0, 0.5, 1.0, 1))
    rig.machine.press("shot")
    rig.wait_state("error")
    rig.c.run_for(100 * MS)
    assert pc.pc.board_error == "bad_shot"
    assert rig.machine.strikes() == []


def test_no_receipt_in_v2_falls_back_to_v1_for_the_next_request():
    rig, pc = negotiated(drop_receipts=5)
    rig.machine.press("shot")
    rig.wait_state("error", 10)
    assert rig.c.last_error["code"] == "no_receipt"
    assert rig.c.comm.link.version == 1  # forgot the negotiation
    pc.shot = protocol.Shot(0.5, 0.5, 1.0, 1)
    rig.machine.press("shot")
    rig.run_until(lambda: rig.machine.strikes())
    first_sent = [d for d in rig.kinds("sent") if d["message"] == "request"][5]
    assert first_sent["protocol"] == 1  # after a fresh hello
