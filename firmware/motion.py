"""Motion planning: acceleration-limited trapezoidal moves of the three steppers, step by step.

A move takes the three axes (x, y, rotation) from their current step counts to target counts
along a straight line in step space: all axes start and stop together. The move follows one
trapezoidal profile of the *fraction* ``s(t)`` of the way done, with speed and acceleration
limits ``min_i(v_i / n_i)`` and ``min_i(a_i / n_i)`` over the moving axes (``n_i`` steps,
``v_i``/``a_i`` the axis limits in steps/s and steps/s²). Every axis then stays within its own
limits, and the move is the fastest straight-line move that does (triangular when too short to
reach full speed). Axis ``i`` makes its ``k``-th step when ``s(t)`` reaches ``(k - ½) / n_i``,
so at any instant each axis is within half a step of the ideal straight line.

Rotation takes the shortest way round: ``rotation_delta`` gives a signed step count of at most
half a revolution. The x/y axes never wrap.

``run_move`` issues the steps in time order through ``step(axis, direction)`` and asks
``before_step()`` before *every* step whether to stop (the cancel check of seed §8.1.2); it
returns the steps actually made, so a stopped move leaves the true position known.
"""

import math

AXES = ("x", "y", "rotation")


def rotation_delta(current: int, target: int, steps_per_revolution: int) -> int:
    """Signed steps of the shortest turn from ``current`` to ``target`` (|result| ≤ spr/2)."""
    delta = (target - current) % steps_per_revolution
    if delta > steps_per_revolution // 2:
        delta -= steps_per_revolution
    return delta


class Profile:
    """A trapezoidal profile of the fraction done, from 0 to 1: speed ``v`` /s, accel ``a`` /s²."""

    def __init__(self, v, a):
        if not (v > 0 and a > 0):
            raise ValueError("profile needs positive speed and acceleration")
        ramp = v * v / (2 * a)  # fraction covered while accelerating to v
        if 2 * ramp >= 1:  # triangular: never reaches v
            ramp = 0.5
            v = math.sqrt(a)
        self.v = v
        self.a = a
        self.ramp = ramp
        self.t_ramp = v / a
        self.duration = 2 * self.t_ramp + (1 - 2 * ramp) / v

    def time_at(self, f: float) -> float:
        """Seconds from the start until the fraction ``f`` (0–1) is done."""
        if f <= self.ramp:
            return math.sqrt(2 * f / self.a)
        if f <= 1 - self.ramp:
            return self.t_ramp + (f - self.ramp) / self.v
        rest = 1 - f
        return self.duration - math.sqrt(2 * (rest if rest > 0 else 0) / self.a)


class Move:
    """A planned straight-line move: signed steps per axis and its profile (None when no steps)."""

    def __init__(self, deltas, max_rate, max_accel):
        self.deltas = tuple(int(d) for d in deltas)
        v = None
        a = None
        for i in range(3):  # (zip's strict= does not exist on MicroPython)
            n = abs(self.deltas[i])
            if n:
                rate = max_rate[i] / n
                accel = max_accel[i] / n
                v = rate if v is None else min(v, rate)
                a = accel if a is None else min(a, accel)
        self.profile = None if v is None else Profile(v, a)

    @property
    def duration(self) -> float:
        """Seconds from first to last step's ideal time (0 for a move of no steps)."""
        return 0.0 if self.profile is None else self.profile.duration

    @property
    def steps(self) -> int:
        return sum(abs(d) for d in self.deltas)

    def peak_rates(self) -> tuple:
        """Highest step rate of each axis during the move, steps/s."""
        if self.profile is None:
            return (0.0, 0.0, 0.0)
        return tuple(abs(d) * self.profile.v for d in self.deltas)

    def schedule(self):
        """Yield ``(t_us, axis_index, direction)`` for every step, in time order."""
        profile = self.profile
        if profile is None:
            return
        counts = [abs(d) for d in self.deltas]
        signs = [1 if d > 0 else -1 for d in self.deltas]
        done = [0, 0, 0]
        upcoming = [
            profile.time_at(0.5 / n) if n else None for n in counts
        ]  # ideal time (s) of each axis's next step
        while True:
            axis = -1
            best = 0.0
            for i in range(3):
                t = upcoming[i]
                if t is not None and (axis < 0 or t < best):
                    axis = i
                    best = t
            if axis < 0:
                return
            yield int(best * 1000000), axis, signs[axis]
            done[axis] += 1
            n = counts[axis]
            upcoming[axis] = profile.time_at((done[axis] + 0.5) / n) if done[axis] < n else None


def run_move(move: Move, clock, step, before_step) -> tuple:
    """Make the steps of ``move`` on time; stop early when ``before_step()`` is true.

    ``clock``: ``now_us()``/``sleep_until_us(t)``; ``step(axis, direction)`` makes one step.
    Returns ``(completed, made)``: whether every step was made, and the signed steps made per
    axis.
    """
    made = [0, 0, 0]
    start = clock.now_us()
    for t_us, axis, direction in move.schedule():
        clock.sleep_until_us(start + t_us)
        if before_step():
            return False, tuple(made)
        step(axis, direction)
        made[axis] += direction
    return True, tuple(made)
