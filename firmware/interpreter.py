"""The shot interpreter (seed §5.4.3): a received shot → checked → a move and a strike.

``validate(shot)`` returns None for an executable shot, else a short reason (seed §8.1.4):
numbers not finite, position outside the reachable ranges, angle outside ``[0, 2π)``, power
not 1, 2 or 3. ``plan_shot`` turns a valid shot into a ``motion.Move`` from the current
position (x and y straight to the tip position, rotation the shortest way to the angle);
``plan_park`` the move to whichever park position is farther from the current position
(seed §5.4.1; a tie goes to the first). ``strike(power)`` fires the striker for that power's
pulse length.
"""

import math

from firmware.motion import Move, rotation_delta

TWO_PI = 2 * math.pi


def _finite(value):
    return type(value) is float and math.isfinite(value)


class ShotInterpreter:
    def __init__(self, config, state, signals):
        self.config = config
        self.state = state
        self.signals = signals

    def validate(self, shot) -> str | None:
        if not (_finite(shot.x) and _finite(shot.y) and _finite(shot.angle)):
            return "shot numbers are not finite"
        if not self.config.reachable(shot.x, shot.y):
            return f"position ({shot.x:.4f}, {shot.y:.4f}) m is not reachable"
        if not 0.0 <= shot.angle < TWO_PI:
            return f"angle {shot.angle:.6f} rad is outside [0, 2pi)"
        if type(shot.power) is not int or not 1 <= shot.power <= 3:
            return f"power {shot.power!r} is not 1, 2 or 3"
        return None

    def _move_to_steps(self, target):
        current = self.state.steps
        spr = self.config.steps_per_revolution
        deltas = (
            target[0] - current[0],
            target[1] - current[1],
            rotation_delta(current[2], target[2], spr),
        )
        return Move(deltas, self.config.max_rate, self.config.max_accel)

    def plan_shot(self, shot) -> Move:
        """The move placing the striker tip at (shot.x, shot.y) facing shot.angle."""
        return self._move_to_steps(self.config.to_steps(shot.x, shot.y, shot.angle))

    def farther_park(self) -> tuple:
        """The park position farther from where the machine is (the first on a tie)."""
        x, y, _ = self.state.pose()
        first, second = self.config.park_positions
        d_first = (first[0] - x) ** 2 + (first[1] - y) ** 2
        d_second = (second[0] - x) ** 2 + (second[1] - y) ** 2
        return second if d_second > d_first else first

    def plan_park(self) -> Move:
        """The move to the farther park position, keeping the striker's angle."""
        px, py = self.farther_park()
        target = self.config.to_steps(px, py, 0.0)
        return self._move_to_steps((target[0], target[1], self.state.steps[2]))

    def pulse_us(self, power: int) -> int:
        return self.config.pulse_us[power - 1]

    def strike(self, power: int) -> int:
        """Fire the striker for the pulse of ``power``; returns the pulse length in µs."""
        pulse = self.pulse_us(power)
        self.signals.striker.fire(pulse)
        return pulse
