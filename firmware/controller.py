"""The controller (seed §5.4.1): the µC program's state machine and main loop.

States: ``homing`` (at power-on, and before the first command if homing never succeeded),
``idle``, ``moving`` (to a park position), ``requesting`` (55 sent, waiting for 200),
``awaiting_shot`` (receipt in, waiting for the shot), ``executing`` (moving to the shot and
striking), ``cooldown`` (after cancel) and ``error`` (the error lamp is lit).

Rules (seed §2, §5.4, §8.1; where the seed is silent the decision is written here):

- Flags from the sensor monitor are taken at scheduled checks, every ``check_period``. Two or
  more flags in one check: all are cleared and nothing happens, unless one is cancel, which
  still acts (§8.1.1).
- ``idle`` and ``error`` accept move and shot; an accepted command puts the error lamp out.
  In every other state move and shot presses are ignored (and reported).
- Move goes to whichever park position is farther from the current position (§5.4.1).
- Cancel is checked before every motor step (§8.1.2): motion stops before the next step, the
  position of the steps actually made is kept, and the striker does not fire. Cancel while
  requesting or awaiting the shot abandons the request. Every cancel starts a cooldown during
  which commands are ignored (§8.1.3); a cancel during the cooldown starts it again, so a
  user can keep hitting stop blindly. Cancel in ``error`` also puts the lamp out.
- The PC's emergency stop (a v2 ``stop`` frame, receipted by the communicator) is a stop
  button pressed from afar: it acts as cancel, at once in a waiting state, and before the
  next motor step (and before the striker) during a motion or homing.
- Every shot frame is receipted (by the communicator). Only in ``requesting`` or
  ``awaiting_shot`` is it executed — a shot in ``requesting`` means the PC's 200 was lost,
  and counts as that receipt. A shot after cancel, or one that nobody asked for, is ignored
  (§2.5).
- A shot that fails validation is not executed: ``error`` with the reason (§8.1.4).
- No receipt after ``attempts`` requests: ``error`` (§8). No shot within ``shot_timeout``
  after the receipt (the PC found none, §8.2.2): ``error``; cancel ends the wait earlier.
- Homing drives x and y towards their home sensors and the rotation to its index at constant
  homing speeds; a sensor not seen within the axis travel plus a margin is an ``error`` (the
  machine stays un-homed and the next command homes again).

Every event goes to ``emit(kind, data)`` with the machine time ``t`` (s) added; kinds:
``state``, ``position``, ``sent``, ``received``, ``button``, ``presses_ignored``,
``press_ignored``, ``cancel``, ``stop`` (the PC's stop received), ``shot_ignored``,
``shot_executed``, ``error``, ``link`` (the protocol version spoken, or the count of garbage
bytes from the PC). An error is also reported
to the PC when the link speaks v2.
"""

from firmware.communicator import Communicator
from firmware.hal import no_events
from firmware.interpreter import ShotInterpreter
from firmware.motion import run_move
from firmware.sensors import FLAG_CANCEL, FLAG_MOVE, FLAG_SHOT
from firmware.state import MachineState

IDLE = "idle"
HOMING = "homing"
MOVING = "moving"
REQUESTING = "requesting"
AWAITING_SHOT = "awaiting_shot"
EXECUTING = "executing"
COOLDOWN = "cooldown"
ERROR = "error"
STATES = (IDLE, HOMING, MOVING, REQUESTING, AWAITING_SHOT, EXECUTING, COOLDOWN, ERROR)

_AXIS_NAMES = ("x", "y", "rotation")


class Controller:
    """The µC program. Give it the config, the clock, the UART, the sensor monitor and the
    signal generator; call ``start()`` once (homing), then ``run_once()`` in a loop."""

    def __init__(self, config, clock, uart, monitor, signals, emit=no_events):
        self.config = config
        self.clock = clock
        self.monitor = monitor
        self.signals = signals
        self._sink = emit
        self.machine = MachineState(config)
        self.interpreter = ShotInterpreter(config, self.machine, signals)
        self.comm = Communicator(uart, config, self.emit)
        self.mode = HOMING
        self.last_error = None
        self._next_check_us = 0
        self._cooldown_until_us = 0
        self._shot_deadline_us = 0
        self._request_cancelled = False
        self._stop_pending = False  # the PC's stop came during a motion: end it at the next step
        self._next_comm_us = 0
        self._next_report_us = 0

    # -- events ------------------------------------------------------------------------------
    def emit(self, kind, data=None):
        event = {} if data is None else data
        event["t"] = self.clock.now_us() / 1000000
        self._sink(kind, event)

    def _set_mode(self, mode, reason=None):
        if mode != self.mode:
            self.mode = mode
            data = {"state": mode}
            if reason:
                data["reason"] = reason
            self.emit("state", data)

    def _report_position(self):
        self.emit("position", self.machine.report())

    def _error(self, code, detail):
        self.last_error = {"code": code, "detail": detail}
        self.signals.error_indicator.set(True)
        self.emit("error", {"code": code, "detail": detail})
        self.comm.report_error(code)
        self._set_mode(ERROR, code)

    # -- main loop ---------------------------------------------------------------------------
    def start(self) -> None:
        """Power-on: home the machine."""
        self.emit("state", {"state": self.mode})
        self.comm.start()
        self._home()

    def run_once(self) -> None:
        """One pass: sample buttons, serve the UART, check flags and timeouts, then wait."""
        now = self.clock.now_us()
        self.monitor.poll(now)
        self._serve_comm(now)
        now = self.clock.now_us()
        if now >= self._next_check_us:
            self._next_check_us = now + self.config.check_period_us
            self._check()
        now = self.clock.now_us()
        if self.mode == COOLDOWN and now >= self._cooldown_until_us:
            self._set_mode(IDLE, "cooldown over")
        elif self.mode == AWAITING_SHOT and now >= self._shot_deadline_us:
            self._error("no_shot", "no shot from the PC within the shot timeout")
        self.clock.sleep_until_us(now + self.config.poll_period_us)

    def run_forever(self) -> None:
        while True:
            self.run_once()

    def run_until(self, done, timeout_us: int) -> bool:
        """Run passes until ``done()`` is true (True) or ``timeout_us`` of clock time (False)."""
        end = self.clock.now_us() + timeout_us
        while not done():
            if self.clock.now_us() >= end:
                return False
            self.run_once()
        return True

    def run_for(self, duration_us: int) -> None:
        self.run_until(lambda: False, duration_us)

    # -- flags -------------------------------------------------------------------------------
    def _check(self):
        flags = self.monitor.take()
        if not flags:
            return
        for flag in flags:
            self.emit("button", {"button": flag})
        if FLAG_CANCEL in flags:
            if len(flags) > 1:
                self.emit("presses_ignored", {"buttons": flags, "reason": "cancel acts alone"})
            self._on_cancel()
            return
        if len(flags) > 1:
            self.emit("presses_ignored", {"buttons": flags, "reason": "simultaneous"})
            return
        flag = flags[0]
        if self.mode not in (IDLE, ERROR):
            self.emit("press_ignored", {"button": flag, "reason": self.mode})
            return
        self.signals.error_indicator.set(False)
        if not self.machine.homed:
            self._home()
            if not self.machine.homed:
                return
        if flag == FLAG_MOVE:
            self._park()
        elif flag == FLAG_SHOT:
            self._request()

    def _on_cancel(self):
        self._stop_pending = False
        if self.mode in (REQUESTING, AWAITING_SHOT):
            self.comm.stop_waiting()
            self._request_cancelled = True
        self.signals.error_indicator.set(False)
        self._cooldown_until_us = self.clock.now_us() + self.config.cooldown_us
        self.emit("cancel", self.machine.report())
        self._set_mode(COOLDOWN, "cancel")

    # -- protocol ----------------------------------------------------------------------------
    def _request(self):
        self._request_cancelled = False
        self._set_mode(REQUESTING)
        self.comm.request(self.clock.now_us())

    def _serve_comm(self, now):
        happened = self.comm.service(now)
        for what, _ in happened:
            if what == "stop":  # acts before a shot read with it: that shot never strikes
                self._stop_pending = True
        for what, value in happened:
            self._on_comm(what, value)

    def _on_comm(self, what, value):
        if what == "receipt":
            if self.mode == REQUESTING:
                self._shot_deadline_us = self.clock.now_us() + self.config.shot_timeout_us
                self._set_mode(AWAITING_SHOT)
        elif what == "stop":
            self.emit("stop", {"state": self.mode})
            if self.mode in (MOVING, EXECUTING, HOMING):
                self._stop_pending = True  # the motion's next check ends it, as cancel does
            else:
                self._on_cancel()
        elif what == "gave_up":
            if self.mode == REQUESTING:
                self._error("no_receipt", f"no receipt from the PC after {value} requests")
        elif what == "shot":
            if self.mode in (REQUESTING, AWAITING_SHOT):
                self.comm.stop_waiting()
                reason = self.interpreter.validate(value)
                if reason is None:
                    self._execute(value)
                else:
                    self._error("bad_shot", reason)
            else:
                if self._request_cancelled:
                    reason = "cancelled"
                elif self.mode in (MOVING, EXECUTING, HOMING):
                    reason = "busy " + self.mode
                else:
                    reason = "not requested"
                self.emit("shot_ignored", {"reason": reason})

    # -- motion ------------------------------------------------------------------------------
    def _before_step(self):
        """The check before every motor step: True stops the motion (cancel raised)."""
        now = self.clock.now_us()
        self.monitor.poll(now)
        if self.monitor.cancel_raised or self._stop_pending:
            return True
        if now >= self._next_comm_us:
            self._next_comm_us = now + self.config.comm_period_us
            self._serve_comm(now)
            if self._stop_pending:
                return True
        if now >= self._next_report_us:
            self._next_report_us = now + self.config.position_report_period_us
            self._report_position()
        return False

    def _step(self, axis, direction):
        self.signals.step(axis, direction)
        self.machine.count(axis, direction)

    def _run_motion(self, move):
        """Run a planned move; True when complete, False when cancelled (then in cooldown)."""
        self._next_comm_us = 0
        self._next_report_us = self.clock.now_us() + self.config.position_report_period_us
        completed, _ = run_move(move, self.clock, self._step, self._before_step)
        self._report_position()
        if completed:
            self._drop_busy_presses()
        else:
            self._stopped_by_cancel()
        return completed

    def _drop_busy_presses(self):
        """Move/shot pressed during a motion were pressed while busy: ignore them."""
        for flag in self.monitor.take():
            self.emit("press_ignored", {"button": flag, "reason": self.mode})

    def _stopped_by_cancel(self):
        flags = self.monitor.take()
        for flag in flags:
            self.emit("button", {"button": flag})
        self._on_cancel()

    def _park(self):
        target = self.interpreter.farther_park()
        self._set_mode(MOVING, "to park ({:.3f}, {:.3f})".format(*target))
        if self._run_motion(self.interpreter.plan_park()):
            self._set_mode(IDLE, "parked")

    def _execute(self, shot):
        self._set_mode(EXECUTING)
        if not self._run_motion(self.interpreter.plan_shot(shot)):
            return
        self.monitor.poll(self.clock.now_us())
        if self.monitor.cancel_raised or self._stop_pending:  # the last check before striking
            self._stopped_by_cancel()
            return
        pulse = self.interpreter.strike(shot.power)
        x, y, angle = self.machine.pose()
        self.emit(
            "shot_executed",
            {
                "x": shot.x,
                "y": shot.y,
                "angle": shot.angle,
                "power": shot.power,
                "pulse_ms": pulse / 1000,
                "placed": [x, y, angle],
            },
        )
        self._set_mode(IDLE, "shot taken")

    def _home(self):
        """Drive every axis to its home sensor; sets ``machine.homed`` on success."""
        self._set_mode(HOMING)
        cfg = self.config
        self.machine.homed = False
        period = [1000000.0 / rate for rate in cfg.homing_rate]
        direction = (-1, -1, 1)
        made = [0, 0, 0]
        done = [False, False, False]
        start = self.clock.now_us()
        next_t = [0.0, 0.0, 0.0]
        while True:
            axis = -1
            for i in range(3):
                if not done[i] and (axis < 0 or next_t[i] < next_t[axis]):
                    axis = i
            if axis < 0:
                break
            self.clock.sleep_until_us(start + int(next_t[axis]))
            if self._before_step():
                self._report_position()
                self._stopped_by_cancel()
                return
            if self.monitor.at_home(axis):
                done[axis] = True
                continue
            if made[axis] >= cfg.homing_travel[axis]:
                self._report_position()
                self._error(
                    "homing_failed",
                    f"home sensor of axis {_AXIS_NAMES[axis]} not found within its travel",
                )
                return
            self._step(axis, direction[axis])
            made[axis] += 1
            next_t[axis] += period[axis]
        self._drop_busy_presses()
        self.machine.steps = [0, 0, 0]
        self.machine.homed = True
        self._report_position()
        self._set_mode(IDLE, "homed")
