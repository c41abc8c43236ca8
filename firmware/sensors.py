"""The sensor monitor (seed §5.4.2): buttons and calibration sensors in, flags out.

Each poll samples every button pin and raises *latched* flags, which the controller takes at its
scheduled checks (``take``); flags raised between two checks count as pressed together
(seed §8.1.1).

- ``move`` and ``shot`` are debounced: a press counts once the pin has read pressed for
  ``debounce`` seconds, and the button must read released as long before it can count again.
- ``cancel`` and every stop button (wired as cancel, seed §3.2.1) count on the first sample that
  reads pressed: a stop must never wait for a debounce. Contact bounce only raises the same flag
  again, which is harmless.
- The home sensors are read directly (``at_home(axis)``): they are active (1) at the axis end.
"""

FLAG_MOVE = "move"
FLAG_CANCEL = "cancel"
FLAG_SHOT = "shot"


class _Button:
    def __init__(self, pin, flag, active_low, debounce_us):
        self.pin = pin
        self.flag = flag
        self.active_low = active_low
        self.debounce_us = debounce_us
        self.pressed = False  # debounced state
        self._since = None  # when the raw reading last changed away from the debounced state

    def sample(self, now_us):
        """True when this sample registers a new press."""
        raw = self.pin.value()
        down = (raw == 0) if self.active_low else (raw != 0)
        if down == self.pressed:
            self._since = None
            return False
        if self._since is None:
            self._since = now_us
        if now_us - self._since < self.debounce_us:
            return False
        self.pressed = down
        self._since = None
        return down


class SensorMonitor:
    """Samples the buttons and home sensors; keeps the raised flags until taken."""

    def __init__(self, move_pin, shot_pin, cancel_pins, home_pins, config):
        debounce = config.debounce_us
        low = config.buttons_active_low
        self._buttons = [_Button(move_pin, FLAG_MOVE, low, debounce)]
        self._buttons.append(_Button(shot_pin, FLAG_SHOT, low, debounce))
        for pin in cancel_pins:  # the cancel button and every stop button
            self._buttons.append(_Button(pin, FLAG_CANCEL, low, 0))
        if len(home_pins) != 3:
            raise ValueError("SensorMonitor needs three home sensors: x, y, rotation")
        self.home_pins = tuple(home_pins)
        self._flags = []

    def poll(self, now_us: int) -> None:
        """Sample every button once; raise the flags of new presses."""
        for button in self._buttons:
            if button.sample(now_us) and button.flag not in self._flags:
                self._flags.append(button.flag)

    @property
    def cancel_raised(self) -> bool:
        return FLAG_CANCEL in self._flags

    def take(self) -> list:
        """The flags raised since the last take (in order of first press), cleared."""
        flags = self._flags
        self._flags = []
        return flags

    def at_home(self, axis: int) -> bool:
        return self.home_pins[axis].value() != 0
