"""The machine state (seed §4.1 State card): where the machine is, kept across commands.

Positions are kept in steps (the truth: every step made is counted) and read in metres and
radians through the config. Until homing has succeeded the position is unknown (``homed`` is
False) and no motion other than homing is allowed.
"""


class MachineState:
    def __init__(self, config):
        self.config = config
        self.steps = [0, 0, 0]  # x, y, rotation (rotation kept in [0, steps_per_revolution))
        self.homed = False

    def count(self, axis: int, direction: int) -> None:
        """Record one step made."""
        if axis == 2:
            self.steps[2] = (self.steps[2] + direction) % self.config.steps_per_revolution
        else:
            self.steps[axis] += direction

    def pose(self) -> tuple:
        """(x, y, angle): m, m, rad in [0, 2π)."""
        return self.config.to_pose(self.steps[0], self.steps[1], self.steps[2])

    def report(self) -> dict:
        x, y, angle = self.pose()
        return {
            "x": x,
            "y": y,
            "angle": angle,
            "steps": list(self.steps),
            "homed": self.homed,
        }
