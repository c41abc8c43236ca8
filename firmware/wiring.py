"""Wiring: the µC program assembled from a set of pins, a UART and a clock.

``PIN_NAMES`` are the connections of the machine. ``build_controller`` takes a dict of them
(pin objects with ``value()``) — ``machine.Pin`` on a board (``firmware/main.py``), the
simulated machine's pins on a PC (``firmware/sim.py``) — and returns a ready ``Controller``.

- outputs: ``step_x``, ``dir_x``, ``step_y``, ``dir_y``, ``step_r``, ``dir_r`` (step/direction
  drivers), ``striker`` (valve), ``error_led``;
- inputs: ``move``, ``shot``, ``cancel`` (a list: the cancel button and every stop button),
  ``home_x``, ``home_y``, ``home_r`` (calibration sensors, 1 at home).
"""

from firmware.controller import Controller
from firmware.hal import no_events
from firmware.sensors import SensorMonitor
from firmware.signals import Indicator, SignalGenerator, Stepper, Striker

OUTPUT_PINS = ("step_x", "dir_x", "step_y", "dir_y", "step_r", "dir_r", "striker", "error_led")
INPUT_PINS = ("move", "shot", "cancel", "home_x", "home_y", "home_r")
PIN_NAMES = OUTPUT_PINS + INPUT_PINS


def build_controller(config, clock, uart, pins, emit=no_events) -> Controller:
    """The µC program on these pins (a dict with every name of ``PIN_NAMES``)."""
    for name in PIN_NAMES:
        if name not in pins:
            needed = ", ".join(PIN_NAMES)
            raise ValueError(f"pin {name!r} missing; the machine needs {needed}")
    cancel = pins["cancel"]
    if not isinstance(cancel, (list, tuple)) or not cancel:
        raise ValueError("pins['cancel'] must be a list: the cancel button and the stop buttons")
    signals = SignalGenerator(
        (
            Stepper(pins["step_x"], pins["dir_x"]),
            Stepper(pins["step_y"], pins["dir_y"]),
            Stepper(pins["step_r"], pins["dir_r"]),
        ),
        Striker(pins["striker"], clock),
        Indicator(pins["error_led"]),
    )
    monitor = SensorMonitor(
        pins["move"],
        pins["shot"],
        cancel,
        (pins["home_x"], pins["home_y"], pins["home_r"]),
        config,
    )
    return Controller(config, clock, uart, monitor, signals, emit)
