"""The machine's configuration: every number the µC program uses, with its unit and default.

The firmware cannot import ``physics/`` (it runs on the board), so its parameters live here as
one dict of SI values. The only table sizes are what the board must be told: the striker tip's
travel (``x_range``, ``y_range``) and its two park positions, the machine limits that
``physics.geometry`` derives from the default table (``[0, L] × [0, W]``, parks ``(0, 0)`` and
``(L, W)``); with the receipt timeout and attempts (``physics.params.Serial``) they agree with
the physics parameters, which ``tests/firmware`` checks. ``firmware.host.config_from_params``
builds a config from a loaded ``Params`` (any table), the way a host configures the board.

Defaults of the drive train (to be set from the real machine's parts):

- x and y: GT2 belt on a 20-tooth pulley (40 mm per revolution), 200-step motors at 1/2
  microstepping → 10 000 steps per metre (0.1 mm per step); 0.4 m/s, 1.5 m/s².
- rotation: 200-step motor, 1/16 microstepping, 1:2 belt reduction → 6400 steps per revolution
  (0.056° per step); π rad/s, 2π rad/s².
- the striker tip lies on the rotation axis, so the gantry position *is* the tip position of the
  shot specification; the home sensors sit at the low end of x and y and at angle 0.
- striker: a pneumatic valve held open 40 / 70 / 110 ms for power 1 / 2 / 3 (to be calibrated
  against ``powers.speeds``).

``make_config(overrides)`` checks everything and returns the working form ``Config`` (times in
integer µs, speeds in steps/s), failing early with a ``ValueError`` that names the key.
"""

import math

DEFAULTS = {
    # Reachable striker-tip positions in the table frame, m: the default table's nose rectangle
    # (physics.geometry's machine limits; the board cannot derive them).
    "x_range": (0.0, 1.848),
    "y_range": (0.0, 0.921),
    # The two "move" set points; Move goes to whichever is farther (seed §5.4.1), m.
    "park_positions": ((0.0, 0.0), (1.848, 0.921)),
    "steps_per_metre_x": 10000.0,
    "steps_per_metre_y": 10000.0,
    "steps_per_revolution": 6400,
    "max_speed": 0.4,  # per translational axis, m/s
    "acceleration": 1.5,  # per translational axis, m/s^2
    "max_angular_speed": math.pi,  # rad/s
    "angular_acceleration": 2 * math.pi,  # rad/s^2
    "homing_speed": 0.1,  # m/s, constant speed towards the home sensors
    "homing_angular_speed": 1.0,  # rad/s
    "homing_margin": 0.05,  # extra travel allowed beyond the range before homing fails, m
    "pulse_ms": (40, 70, 110),  # striker valve open time for power 1, 2, 3, ms
    "receipt_timeout": 0.5,  # s to wait for a 200 before resending the 55 (physics Serial)
    "attempts": 5,  # 55s sent before giving up (physics Serial)
    "shot_timeout": 90.0,  # s to wait for the shot after the receipt (seed §10.1 total budget)
    "frame_timeout": 0.2,  # s a partial shot frame may wait for its remaining bytes
    "cooldown": 1.0,  # s after cancel during which commands are ignored (seed §8.1.3)
    "debounce": 0.01,  # s a button must read pressed (then released) to count
    "check_period": 0.02,  # s between flag checks: presses within one check are simultaneous
    "poll_period": 0.002,  # s between pin samples while waiting
    "comm_period": 0.01,  # s between UART reads during motion
    "position_report_period": 0.1,  # s between position events during motion
    "buttons_active_low": True,  # buttons and stop buttons pull their pin to 0 when pressed
}


def _number(config, key, positive=True):
    value = config[key]
    if type(value) not in (int, float) or not math.isfinite(value):
        raise ValueError(f"config {key} = {value!r} must be a finite number")
    if positive and value <= 0:
        raise ValueError(f"config {key} = {value!r} must be positive")
    return float(value)


def _pair(config, key):
    value = config[key]
    try:
        low, high = float(value[0]), float(value[1])
        if len(value) != 2:
            raise ValueError
    except (TypeError, ValueError, IndexError):
        raise ValueError(f"config {key} = {value!r} must be a pair (low, high)") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"config {key} = {value!r} needs finite low < high")
    return low, high


def _us(seconds):
    return int(round(seconds * 1000000))


class Config:
    """The checked configuration in working units (steps, steps/s, µs). Build with make_config."""

    def __init__(self, values):
        self.values = values
        self.x_range = _pair(values, "x_range")
        self.y_range = _pair(values, "y_range")
        self.steps_per_metre_x = _number(values, "steps_per_metre_x")
        self.steps_per_metre_y = _number(values, "steps_per_metre_y")
        spr = values["steps_per_revolution"]
        if type(spr) is not int or spr < 4:
            raise ValueError(f"config steps_per_revolution = {spr!r} must be an int >= 4")
        self.steps_per_revolution = spr
        parks = values["park_positions"]
        try:
            self.park_positions = tuple((float(p[0]), float(p[1])) for p in parks)
        except (TypeError, ValueError, IndexError):
            raise ValueError(f"config park_positions = {parks!r} must be two (x, y)") from None
        if len(self.park_positions) != 2:
            raise ValueError("config park_positions needs exactly two (x, y) positions")
        for px, py in self.park_positions:
            if not self.reachable(px, py):
                raise ValueError(f"config park position ({px!r}, {py!r}) is not reachable")
        # Per-axis limits in steps: x, y, rotation.
        self.max_rate = (
            _number(values, "max_speed") * self.steps_per_metre_x,
            _number(values, "max_speed") * self.steps_per_metre_y,
            _number(values, "max_angular_speed") * spr / (2 * math.pi),
        )
        self.max_accel = (
            _number(values, "acceleration") * self.steps_per_metre_x,
            _number(values, "acceleration") * self.steps_per_metre_y,
            _number(values, "angular_acceleration") * spr / (2 * math.pi),
        )
        self.homing_rate = (
            _number(values, "homing_speed") * self.steps_per_metre_x,
            _number(values, "homing_speed") * self.steps_per_metre_y,
            _number(values, "homing_angular_speed") * spr / (2 * math.pi),
        )
        margin = _number(values, "homing_margin", positive=False)
        if margin < 0:
            raise ValueError("config homing_margin must be >= 0")
        self.homing_travel = (
            int(math.ceil((self.x_range[1] - self.x_range[0] + margin) * self.steps_per_metre_x)),
            int(math.ceil((self.y_range[1] - self.y_range[0] + margin) * self.steps_per_metre_y)),
            spr + spr // 8,
        )
        pulses = values["pulse_ms"]
        if len(pulses) != 3:
            raise ValueError("config pulse_ms needs three pulse lengths (power 1, 2, 3)")
        self.pulse_us = tuple(_us(_number({"p": p}, "p") / 1000.0) for p in pulses)
        self.receipt_timeout_us = _us(_number(values, "receipt_timeout"))
        attempts = values["attempts"]
        if type(attempts) is not int or attempts < 1:
            raise ValueError(f"config attempts = {attempts!r} must be an int >= 1")
        self.attempts = attempts
        self.shot_timeout_us = _us(_number(values, "shot_timeout"))
        self.frame_timeout_us = _us(_number(values, "frame_timeout"))
        self.cooldown_us = _us(_number(values, "cooldown", positive=False))
        self.debounce_us = _us(_number(values, "debounce", positive=False))
        self.check_period_us = _us(_number(values, "check_period"))
        self.poll_period_us = _us(_number(values, "poll_period"))
        self.comm_period_us = _us(_number(values, "comm_period"))
        self.position_report_period_us = _us(_number(values, "position_report_period"))
        self.buttons_active_low = bool(values["buttons_active_low"])

    def reachable(self, x, y):
        """True when the striker tip can be placed at (x, y), m."""
        return self.x_range[0] <= x <= self.x_range[1] and self.y_range[0] <= y <= self.y_range[1]

    def to_steps(self, x, y, angle):
        """Axis positions in steps of a pose (x, y in m, angle in rad; angle wrapped)."""
        sx = int(round((x - self.x_range[0]) * self.steps_per_metre_x))
        sy = int(round((y - self.y_range[0]) * self.steps_per_metre_y))
        sr = int(round(angle / (2 * math.pi) * self.steps_per_revolution))
        return sx, sy, sr % self.steps_per_revolution

    def to_pose(self, sx, sy, sr):
        """The pose (x, y in m, angle in rad in [0, 2π)) of axis positions in steps."""
        spr = self.steps_per_revolution
        return (
            self.x_range[0] + sx / self.steps_per_metre_x,
            self.y_range[0] + sy / self.steps_per_metre_y,
            (sr % spr) * 2 * math.pi / spr,
        )


def make_config(overrides=None) -> Config:
    """The defaults with ``overrides`` ({key: value}) applied, checked (ValueError if not)."""
    values = dict(DEFAULTS)
    if overrides:
        for key in overrides:
            if key not in DEFAULTS:
                known = ", ".join(sorted(DEFAULTS))
                raise ValueError(f"unknown config key {key!r}; known keys: {known}")
            values[key] = overrides[key]
    return Config(values)
