"""The signal generator (seed §4.1): the pins that drive the machine's actuators.

- ``Stepper``: a step/direction driver. One rising edge on the step pin is one step; the
  direction pin is set first (1 = towards larger step counts, unless ``invert``). The pulse is as
  short as two pin writes, which on any MicroPython board is longer than a driver's minimum
  (~2 µs).
- ``Striker``: the pneumatic end-effector's valve, held open for a pulse length.
- ``Indicator``: an LED (the error indicator).
- ``SignalGenerator``: the three steppers (x, y, rotation), the striker and the error LED.
"""


class Stepper:
    """One stepper driver behind a step pin and a direction pin."""

    def __init__(self, step_pin, dir_pin, invert=False):
        self.step_pin = step_pin
        self.dir_pin = dir_pin
        self.invert = invert
        self._direction = 0
        step_pin.value(0)

    def step(self, direction: int) -> None:
        """One step; ``direction`` +1 or -1."""
        if direction != self._direction:
            level = 1 if direction > 0 else 0
            self.dir_pin.value(level ^ 1 if self.invert else level)
            self._direction = direction
        self.step_pin.value(1)
        self.step_pin.value(0)


class Striker:
    """The pneumatic striker: its valve pin is held high for the pulse."""

    def __init__(self, pin, clock):
        self.pin = pin
        self.clock = clock
        pin.value(0)

    def fire(self, pulse_us: int) -> None:
        self.pin.value(1)
        self.clock.sleep_us(pulse_us)
        self.pin.value(0)


class Indicator:
    """An on/off lamp."""

    def __init__(self, pin):
        self.pin = pin
        self.on = False
        pin.value(0)

    def set(self, on: bool) -> None:
        if on != self.on:
            self.pin.value(1 if on else 0)
            self.on = on


class SignalGenerator:
    """Every actuator of the machine: steppers x, y, rotation; the striker; the error lamp."""

    def __init__(self, steppers, striker, error_indicator):
        if len(steppers) != 3:
            raise ValueError("SignalGenerator needs three steppers: x, y, rotation")
        self.steppers = tuple(steppers)
        self.striker = striker
        self.error_indicator = error_indicator

    def step(self, axis: int, direction: int) -> None:
        self.steppers[axis].step(direction)
