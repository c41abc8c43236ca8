"""The µC program on the simulated machine and a fake clock: seed §2, §5.4 and §8.1."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware import protocol, sim
from firmware.config import make_config
from firmware.controller import STATES

MS = 1000
S = 1_000_000
TIMING_TOLERANCE_US = 3 * MS  # the main loop samples every poll period (2 ms)
POSITION_TOLERANCE_M = 1e-4  # one step is 0.1 mm
ANGLE_TOLERANCE_RAD = 2 * math.pi / 6400  # one rotation step
# The last steps of the axes of one move fall within this fraction of its duration (each axis
# steps at the middle of its own step intervals; near the end the speed tends to 0).
STRAIGHT_LINE_FRACTION = 0.01


class Rig:
    """A controller on a simulated machine with its events kept."""

    def __init__(self, config=None, start_pose=None, peer=None):
        self.events = []
        self.c, self.machine, self.link, self.clock = sim.build(
            config=config, start_pose=start_pose, peer=peer, emit=self._keep
        )
        self.c.start()

    def _keep(self, kind, data):
        self.events.append((kind, dict(data)))

    def kinds(self, kind):
        return [d for k, d in self.events if k == kind]

    def states(self):
        return [d["state"] for d in self.kinds("state")]

    def run_until(self, done, seconds=30):
        assert self.c.run_until(done, int(seconds * S)), f"timed out in {self.c.mode}"

    def step_times(self, after_us=-1):
        return [
            t
            for t, n, v in self.machine.recording.entries
            if n.startswith("step_") and v and t > after_us
        ]


def shot_rig(shot, **kw):
    pc = sim.ScriptedPC(shot=shot, **kw)
    rig = Rig(peer=pc)
    return rig, pc


def test_take_a_shot_moves_turns_and_strikes():
    rig, pc = shot_rig(protocol.Shot(1.2, 0.6, math.pi / 2, 3))
    rig.machine.press("shot")
    rig.run_until(lambda: rig.machine.strikes() and rig.c.mode == "idle")
    x, y, angle = rig.machine.pose()
    assert abs(x - 1.2) < POSITION_TOLERANCE_M and abs(y - 0.6) < POSITION_TOLERANCE_M
    assert abs(angle - math.pi / 2) < ANGLE_TOLERANCE_RAD
    assert rig.machine.strikes()[0][1] == 110 * MS  # power 3's pulse
    assert rig.link.sent(hellos=False) == b"\x37\xc8"  # one request, one receipt of the shot
    assert rig.states()[-4:] == ["requesting", "awaiting_shot", "executing", "idle"]
    (done,) = rig.kinds("shot_executed")
    assert done["power"] == 3 and done["pulse_ms"] == 110
    assert not rig.machine.crashes()


@pytest.mark.parametrize("power,pulse_ms", [(1, 40), (2, 70), (3, 110)])
def test_pulse_length_per_power(power, pulse_ms):
    rig, _ = shot_rig(protocol.Shot(0.3, 0.3, 0.0, power))
    rig.machine.press("shot")
    rig.run_until(lambda: rig.machine.strikes())
    assert rig.machine.strikes()[0][1] == pulse_ms * MS


def test_five_requests_half_a_second_apart_then_error():
    rig, pc = shot_rig(None, drop_receipts=99)
    rig.machine.press("shot")
    rig.run_until(lambda: rig.c.mode == "error")
    sends = [t for t, d in rig.link.written if d == b"\x37"]
    assert len(sends) == 5
    for a, b in zip(sends, sends[1:], strict=False):
        assert abs((b - a) - 500 * MS) <= TIMING_TOLERANCE_US
    (error,) = rig.kinds("error")
    assert error["code"] == "no_receipt"
    # the error follows the 5th request's own timeout
    assert abs(error["t"] * S - (sends[-1] + 500 * MS)) <= TIMING_TOLERANCE_US
    assert rig.machine.error_led.level == 1
    rig.c.run_for(3 * S)
    assert len([d for _, d in rig.link.written if d == b"\x37"]) == 5  # it really stopped


def test_receipt_on_the_third_attempt_is_enough():
    rig, pc = shot_rig(protocol.Shot(0.5, 0.4, 1.0, 1), drop_receipts=2)
    rig.machine.press("shot")
    rig.run_until(lambda: rig.machine.strikes())
    assert pc.requests == 3 and rig.kinds("error") == []


def test_shot_while_still_requesting_counts_as_receipt():
    # The PC's 200 was lost but its shot arrives: the µC executes it and stops resending.
    rig = Rig()
    rig.machine.press("shot")
    rig.run_until(lambda: rig.c.mode == "requesting")
    rig.link.deliver(protocol.encode_shot(0.4, 0.4, 0.5, 2))
    rig.run_until(lambda: rig.machine.strikes())
    assert rig.link.sent().count(b"\x37") == 1


def test_no_shot_within_the_shot_timeout_is_an_error():
    config = make_config({"shot_timeout": 5.0})
    rig = Rig(config=config, peer=sim.ScriptedPC(shot=None))
    rig.machine.press("shot")
    rig.run_until(lambda: rig.c.mode == "awaiting_shot")
    start = rig.clock.now_us()
    rig.run_until(lambda: rig.c.mode == "error", 10)
    assert abs(rig.clock.now_us() - start - 5 * S) <= TIMING_TOLERANCE_US
    assert rig.c.last_error["code"] == "no_shot"


def test_cancel_mid_motion_stops_within_one_step_and_keeps_the_position():
    rig = Rig()  # at home (0, 0): move goes to the far park (1.848, 0.921)
    rig.machine.press("move")
    press_at = rig.clock.now_us() + 1500 * MS  # the motion runs inside one pass: schedule first
    rig.machine.press("cancel", at_us=press_at)
    rig.run_until(lambda: rig.c.mode == "cooldown")
    assert len(rig.step_times(after_us=press_at)) <= 1  # stopped before the next step
    assert tuple(rig.c.machine.steps) == rig.machine.steps()  # stored position = real position
    x, y, _ = rig.machine.pose()
    assert 0.1 < x < 1.7 and 0.05 < y < 0.85  # really stopped mid-way
    (cancel,) = rig.kinds("cancel")
    assert abs(cancel["x"] - x) < POSITION_TOLERANCE_M
    assert "moving" in rig.states() and rig.states()[-1] == "cooldown"


def test_presses_during_a_motion_are_ignored_not_kept():
    rig = Rig()
    rig.machine.press("move")
    rig.machine.press("shot", at_us=rig.clock.now_us() + 1 * S)  # mid-way to the far park
    rig.run_until(lambda: any(d.get("reason") == "parked" for d in rig.kinds("state")))
    rig.c.run_for(500 * MS)
    assert rig.c.mode == "idle" and rig.link.sent(hellos=False) == b""
    assert [d["button"] for d in rig.kinds("press_ignored")] == ["shot"]


def test_stop_button_cancels_a_shot_before_the_strike():
    rig, _ = shot_rig(protocol.Shot(1.8, 0.9, 3.0, 3))
    rig.machine.press("shot")
    rig.run_until(lambda: rig.c.mode == "awaiting_shot")
    rig.machine.press("stop2", at_us=rig.clock.now_us() + 1 * S)
    rig.run_until(lambda: rig.c.mode == "cooldown")
    assert rig.machine.strikes() == []
    assert tuple(rig.c.machine.steps) == rig.machine.steps()
    assert rig.machine.steps() != (0, 0, 0)


def test_cooldown_ignores_commands_then_accepts():
    config = make_config({"cooldown": 1.0})
    rig = Rig(config=config)
    rig.machine.press("cancel")
    rig.run_until(lambda: rig.c.mode == "cooldown")
    start = rig.clock.now_us()
    rig.machine.press("move", at_us=start + 300 * MS)
    rig.c.run_for(900 * MS)
    assert rig.machine.steps() == (0, 0, 0)
    assert any(d["reason"] == "cooldown" for d in rig.kinds("press_ignored"))
    rig.run_until(lambda: rig.c.mode == "idle", 1)
    assert abs(rig.clock.now_us() - start - 1 * S) <= TIMING_TOLERANCE_US + config.check_period_us
    rig.machine.press("move")
    rig.run_until(lambda: rig.machine.steps() != (0, 0, 0), 10)


def test_cancel_during_cooldown_starts_it_again():
    rig = Rig(config=make_config({"cooldown": 1.0}))
    rig.machine.press("cancel")
    rig.run_until(lambda: rig.c.mode == "cooldown")
    start = rig.clock.now_us()
    rig.machine.press("cancel", at_us=start + 700 * MS)
    rig.run_until(lambda: rig.c.mode == "idle", 5)
    assert rig.clock.now_us() - start >= 1700 * MS - TIMING_TOLERANCE_US


def test_simultaneous_move_and_shot_do_nothing():
    rig = Rig()
    rig.machine.press("move")
    rig.machine.press("shot")
    rig.c.run_for(1 * S)
    assert rig.c.mode == "idle" and rig.link.sent(hellos=False) == b""
    assert rig.machine.steps() == (0, 0, 0)
    (ignored,) = rig.kinds("presses_ignored")
    assert sorted(ignored["buttons"]) == ["move", "shot"]


def test_simultaneous_presses_with_cancel_still_cancel():
    rig = Rig()
    rig.machine.press("shot")
    rig.machine.press("stop1")
    rig.c.run_for(200 * MS)
    assert rig.c.mode == "cooldown" and rig.link.sent(hellos=False) == b""


def test_presses_in_separate_checks_are_not_simultaneous():
    rig = Rig(peer=sim.ScriptedPC(shot=None))
    rig.machine.press("shot")
    rig.machine.press("move", at_us=rig.clock.now_us() + 100 * MS)  # several checks later
    rig.c.run_for(500 * MS)
    assert rig.c.mode == "awaiting_shot"  # the shot was taken; move was ignored as busy
    assert any(d["button"] == "move" for d in rig.kinds("press_ignored"))


def test_shot_after_cancel_is_receipted_and_ignored():
    rig, pc = shot_rig(protocol.Shot(0.5, 0.5, 1.0, 1), shot_delay_us=2 * S)
    rig.machine.press("shot")
    rig.run_until(lambda: rig.c.mode == "awaiting_shot")
    rig.machine.press("cancel")
    rig.c.run_for(4 * S)
    assert pc.receipts == 1
    assert rig.machine.strikes() == [] and rig.machine.steps() == (0, 0, 0)
    (ignored,) = rig.kinds("shot_ignored")
    assert ignored["reason"] == "cancelled"


def test_unrequested_shot_is_receipted_and_ignored():
    rig = Rig()
    rig.link.deliver(protocol.encode_shot(0.5, 0.5, 1.0, 1))
    rig.c.run_for(200 * MS)
    assert rig.link.sent(hellos=False) == b"\xc8" and rig.machine.steps() == (0, 0, 0)
    assert rig.kinds("shot_ignored")[0]["reason"] == "not requested"


@pytest.mark.parametrize(
    "shot",
    [
        protocol.Shot(float("nan"), 0.5, 1.0, 1),
        protocol.Shot(0.5, float("inf"), 1.0, 1),
        protocol.Shot(1.9, 0.5, 1.0, 1),
        protocol.Shot(0.5, -0.001, 1.0, 1),
        protocol.Shot(0.5, 0.5, 2 * math.pi, 1),
        protocol.Shot(0.5, 0.5, -1e-9, 1),
        protocol.Shot(0.5, 0.5, 1.0, 0),
        protocol.Shot(0.5, 0.5, 1.0, 4),
    ],
)
def test_bad_shot_is_receipted_not_executed_and_lights_the_error(shot):
    rig, pc = shot_rig(shot)
    rig.machine.press("shot")
    rig.run_until(lambda: rig.c.mode == "error")
    rig.c.run_for(300 * MS)
    assert pc.receipts == 1
    assert rig.machine.steps() == (0, 0, 0) and rig.machine.strikes() == []
    assert rig.machine.error_led.level == 1
    assert rig.c.last_error["code"] == "bad_shot"
    # the next accepted command puts the lamp out
    rig.machine.press("move")
    rig.run_until(lambda: rig.machine.error_led.level == 0, 1)


@pytest.mark.parametrize(
    "start,park",
    [((0.1, 0.1, 0.0), (1.848, 0.921)), ((1.7, 0.8, 0.0), (0.0, 0.0)), ((0.9, 0.1, 0.0), None)],
)
def test_move_goes_to_the_farther_park_position(start, park):
    rig = Rig()
    d0 = math.dist(start[:2], (0.0, 0.0))
    d1 = math.dist(start[:2], (1.848, 0.921))
    expected = park or ((0.0, 0.0) if d0 > d1 else (1.848, 0.921))
    # the machine stands at `start` (both its true and its stored position)
    steps = rig.c.config.to_steps(*start)
    rig.c.machine.steps[:] = list(steps)
    rig.machine.x.position, rig.machine.y.position = steps[0], steps[1]
    rig.machine.press("move")
    rig.run_until(lambda: any(d.get("reason") == "parked" for d in rig.kinds("state")), 15)
    x, y, _ = rig.machine.pose()
    assert math.dist((x, y), expected) < POSITION_TOLERANCE_M


def test_rotation_takes_the_shortest_way():
    rig, _ = shot_rig(protocol.Shot(0.2, 0.2, 5.5, 1))  # from 0 rad: 0.78 rad clockwise
    rig.machine.press("shot")
    rig.run_until(lambda: rig.machine.strikes())
    turn = rig.machine.rotation.steps_made
    assert turn == round((2 * math.pi - 5.5) / (2 * math.pi) * 6400)
    assert rig.machine.rotation.position == -turn  # it turned the negative way


def test_motion_respects_speed_and_acceleration_limits():
    config = make_config()
    rig, _ = shot_rig(protocol.Shot(1.8, 0.9, math.pi, 1))
    rig.machine.press("shot")
    rig.run_until(lambda: rig.machine.strikes())
    xs = [t for t, v in rig.machine.recording.of("step_x") if v]
    intervals = [b - a for a, b in zip(xs, xs[1:], strict=False)]
    min_interval = 1e6 / config.max_rate[0]
    assert min(intervals) >= min_interval - 1  # µs rounding of the schedule
    # speed after the first 0.1 s never exceeds what the acceleration allows (v ≤ a t)
    t0 = xs[0]
    for t, dt in zip(xs[1:], intervals, strict=False):
        if 0.1 * S < t - t0 < 0.2 * S:
            speed = 1e6 / dt
            assert speed <= config.max_accel[0] * (t - t0) / 1e6 * 1.05 + 50
    # all three axes start and finish together (one straight-line move)
    ends = [rig.machine.recording.of(n)[-1][0] for n in ("step_x", "step_y", "step_r")]
    assert max(ends) - min(ends) < STRAIGHT_LINE_FRACTION * (xs[-1] - xs[0])


def test_homing_from_anywhere_finds_the_sensors():
    rig = Rig(start_pose=(0.7, 0.3, 2.0))
    assert rig.c.mode == "idle" and rig.c.machine.homed
    assert rig.machine.steps() == (0, 0, 0) and rig.c.machine.steps == [0, 0, 0]
    assert not rig.machine.crashes()


def test_homing_fails_cleanly_when_a_sensor_never_triggers():
    c, machine, link, clock = sim.build(start_pose=(0.3, 0.2, 0.0))
    machine.pins["home_y"]._read = lambda: 0  # a broken sensor: never reads home
    c.start()
    assert c.mode == "error" and not c.machine.homed
    assert c.last_error["code"] == "homing_failed" and "axis y" in c.last_error["detail"]


def test_a_bounce_shorter_than_the_debounce_is_no_press():
    rig = Rig()
    rig.machine.press("move", hold_us=4 * MS)  # debounce is 10 ms
    rig.c.run_for(500 * MS)
    assert rig.kinds("button") == [] and rig.machine.steps() == (0, 0, 0)


def test_config_rejects_bad_values_with_the_key_named():
    for bad in [
        {"max_speed": -1},
        {"x_range": (1.0, 0.5)},
        {"pulse_ms": (10, 20)},
        {"attempts": 0},
        {"park_positions": ((0.0, 0.0), (5.0, 0.0))},
        {"no_such_key": 1},
    ]:
        with pytest.raises(ValueError, match=next(iter(bad)).split("_")[0]):
            make_config(bad)


# -- property: any button sequence on a small machine ------------------------------------------

SMALL = {
    "x_range": (0.0, 0.3),
    "y_range": (0.0, 0.2),
    "park_positions": ((0.0, 0.0), (0.3, 0.2)),
}
BUTTONS = ["move", "shot", "cancel", "stop1"]


class AnsweringPC:
    """Answers every 55 with 200 and then one shot from ``shots`` (cycling)."""

    def __init__(self, shots, delay_us):
        self.shots = shots
        self.delay_us = delay_us
        self.parser = protocol.Parser(protocol.FROM_MCU)
        self.sent_shots = []

    def __call__(self, link, data):
        now = link.clock.now_us()
        for message in self.parser.feed(data):
            if message.kind == "request":
                shot = self.shots[len(self.sent_shots) % len(self.shots)]
                self.sent_shots.append(shot)
                link.deliver(b"\xc8", now + self.delay_us)
                link.deliver(shot.to_bytes(), now + 2 * self.delay_us)


shots_strategy = st.lists(
    st.builds(
        protocol.Shot,
        st.floats(-0.1, 0.4),
        st.floats(-0.1, 0.3),
        st.floats(-1.0, 7.0),
        st.integers(0, 4),
    ),
    min_size=1,
    max_size=3,
)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 3000), st.sampled_from(BUTTONS)), max_size=6),
    shots_strategy,
    st.integers(1, 400),
)
def test_any_button_sequence_keeps_the_machine_consistent(presses, shots, delay_ms):
    pc = AnsweringPC(shots, delay_ms * MS)
    rig = Rig(config=make_config(SMALL), peer=pc)
    start = rig.clock.now_us()
    for t_ms, button in presses:
        rig.machine.press(button, at_us=start + t_ms * MS)
    rig.c.run_for(6 * S)
    assert rig.c.mode in STATES
    assert rig.machine.crashes() == []  # never driven past an axis end
    assert tuple(rig.c.machine.steps) == rig.machine.steps()  # stored position is the truth
    executed = rig.kinds("shot_executed")
    assert len(rig.machine.strikes()) == len(executed)
    for event in executed:  # only valid shots the PC sent are ever struck
        shot = protocol.Shot(event["x"], event["y"], event["angle"], event["power"])
        assert shot in pc.sent_shots and rig.c.interpreter.validate(shot) is None
    # every shot frame the µC received was receipted
    assert rig.link.sent().count(b"\xc8") == len(rig.kinds("received")) - sum(
        1 for d in rig.kinds("received") if d["message"] == "receipt"
    )
