"""The simulated machine: a host implementation of the hardware the µC program drives.

Runs on CPython and on MicroPython (the MicroPython checks use it too).

- ``FakeClock``: time that passes only when the program waits (tests run in no real time).
- ``SimMachine``: steppers that move one step per rising edge of their step pin, in the
  direction of their direction pin; home sensors active at the low end of x and y and at angle 0
  of the rotation; the striker valve; the error lamp; buttons (move, shot, cancel and
  ``stop_buttons`` stop buttons) that can be pressed at a time for a hold time; and a
  ``recording`` of every signal as ``(t_us, name, value)``: every output pin change, every
  button press and release. Its ``pins`` dict plugs into ``wiring.build_controller``.
- ``FakeLink``: a UART whose far end is a script on the same clock (``ScriptedPC``: a PC that
  receipts requests and then sends a shot, on protocol v1 or v2 through ``firmware.link``,
  with knobs for lost and late bytes).

The machine's starting pose is at home (the low corner, angle 0) unless ``start_pose`` is given;
a stepper driven past its axis ends records a ``crash`` (a real machine would hit its frame).
"""

from firmware import protocol


class FakeClock:
    """µs time that advances only when someone sleeps."""

    def __init__(self, start_us=0):
        self.t = start_us

    def now_us(self) -> int:
        return self.t

    def sleep_us(self, us: int) -> None:
        if us > 0:
            self.t += int(us)

    def sleep_until_us(self, t_us: int) -> None:
        if t_us > self.t:
            self.t = int(t_us)


class Recorder:
    """Every signal with its time; ``limit`` keeps only the newest entries (None: all)."""

    def __init__(self, clock, limit=None):
        self.clock = clock
        self.limit = limit
        self.entries = []

    def add(self, name, value):
        self.entries.append((self.clock.now_us(), name, value))
        if self.limit is not None and len(self.entries) > 2 * self.limit:
            self.entries = self.entries[-self.limit :]

    def of(self, name) -> list:
        """``(t_us, value)`` of one signal."""
        return [(t, v) for t, n, v in self.entries if n == name]


class OutputPin:
    """An output: records each change and tells ``on_change(value)``."""

    def __init__(self, name, recorder, on_change=None):
        self.name = name
        self.recorder = recorder
        self.on_change = on_change
        self.level = 0

    def value(self, v=None):
        if v is None:
            return self.level
        v = 1 if v else 0
        if v != self.level:
            self.level = v
            self.recorder.add(self.name, v)
            if self.on_change is not None:
                self.on_change(v)
        return None


class InputPin:
    """An input whose level a function of the machine gives."""

    def __init__(self, read):
        self._read = read

    def value(self, v=None):
        return self._read()


class Button:
    """A push button: pressed over scheduled intervals of clock time; reads 0 when pressed
    (active low, as wired with a pull-up) unless ``active_low`` is False."""

    def __init__(self, name, clock, recorder, active_low=True):
        self.name = name
        self.clock = clock
        self.recorder = recorder
        self.active_low = active_low
        self._presses = []  # (start_us, end_us)
        self._queued = []  # presses from another thread, moved over by is_down
        self._down = False

    def press(self, at_us=None, hold_us=100000):
        start = self.clock.now_us() if at_us is None else at_us
        self._queued.append((start, start + hold_us))

    def is_down(self, now):
        while self._queued:
            self._presses.append(self._queued.pop(0))
        down = False
        keep = []
        for start, end in self._presses:
            if end > now:
                keep.append((start, end))
                if start <= now:
                    down = True
        self._presses = keep
        if down != self._down:
            self._down = down
            self.recorder.add("button_" + self.name, 1 if down else 0)
        return down

    def value(self, v=None):
        down = self.is_down(self.clock.now_us())
        return (0 if down else 1) if self.active_low else (1 if down else 0)


class SimStepper:
    """A stepper and its axis: one step per rising step edge, signed by the direction pin."""

    def __init__(self, name, recorder, position, low=None, high=None):
        self.name = name
        self.recorder = recorder
        self.position = position
        self.low = low
        self.high = high
        self.steps_made = 0
        self.dir_pin = OutputPin("dir_" + name, recorder)
        self.step_pin = OutputPin("step_" + name, recorder, self._edge)

    def _edge(self, level):
        if level:
            self.position += 1 if self.dir_pin.level else -1
            self.steps_made += 1
            if (self.low is not None and self.position < self.low) or (
                self.high is not None and self.position > self.high
            ):
                self.recorder.add("crash_" + self.name, self.position)


class SimMachine:
    """The whole simulated machine on ``clock``; ``pins`` for ``wiring.build_controller``."""

    def __init__(self, config, clock, start_pose=None, stop_buttons=2, record_limit=None):
        self.config = config
        self.clock = clock
        self.recording = Recorder(clock, record_limit)
        if start_pose is None:
            start_steps = (0, 0, 0)
        else:
            start_steps = config.to_steps(start_pose[0], start_pose[1], start_pose[2])
        travel_x = int(round((config.x_range[1] - config.x_range[0]) * config.steps_per_metre_x))
        travel_y = int(round((config.y_range[1] - config.y_range[0]) * config.steps_per_metre_y))
        self.x = SimStepper("x", self.recording, start_steps[0], 0, travel_x)
        self.y = SimStepper("y", self.recording, start_steps[1], 0, travel_y)
        self.rotation = SimStepper("r", self.recording, start_steps[2])
        self.striker = OutputPin("striker", self.recording)
        self.error_led = OutputPin("error_led", self.recording)
        low = config.buttons_active_low
        self.buttons = {
            "move": Button("move", clock, self.recording, low),
            "shot": Button("shot", clock, self.recording, low),
            "cancel": Button("cancel", clock, self.recording, low),
        }
        stops = []
        for i in range(stop_buttons):
            name = "stop" + str(i + 1)
            self.buttons[name] = Button(name, clock, self.recording, low)
            stops.append(self.buttons[name])
        spr = config.steps_per_revolution
        self.pins = {
            "step_x": self.x.step_pin,
            "dir_x": self.x.dir_pin,
            "step_y": self.y.step_pin,
            "dir_y": self.y.dir_pin,
            "step_r": self.rotation.step_pin,
            "dir_r": self.rotation.dir_pin,
            "striker": self.striker,
            "error_led": self.error_led,
            "move": self.buttons["move"],
            "shot": self.buttons["shot"],
            "cancel": [self.buttons["cancel"]] + stops,
            "home_x": InputPin(lambda: 1 if self.x.position <= 0 else 0),
            "home_y": InputPin(lambda: 1 if self.y.position <= 0 else 0),
            "home_r": InputPin(lambda: 1 if self.rotation.position % spr == 0 else 0),
        }

    def press(self, button: str, at_us=None, hold_us=100000) -> None:
        """Press ``button`` (move, shot, cancel, stop1, …; "stop" = stop1) now or at ``at_us``."""
        if button == "stop":
            button = "stop1"
        if button not in self.buttons:
            raise ValueError("no button {!r}; buttons: {}".format(button, ", ".join(self.buttons)))
        self.buttons[button].press(at_us, hold_us)

    def steps(self) -> tuple:
        """The true axis positions in steps (rotation wrapped to one revolution)."""
        spr = self.config.steps_per_revolution
        return (self.x.position, self.y.position, self.rotation.position % spr)

    def pose(self) -> tuple:
        """The true pose: x, y in m, angle in rad."""
        sx, sy, sr = self.steps()
        return self.config.to_pose(sx, sy, sr)

    def strikes(self) -> list:
        """``(start_us, pulse_us)`` of every striker pulse."""
        out = []
        start = None
        for t, level in self.recording.of("striker"):
            if level:
                start = t
            elif start is not None:
                out.append((start, t - start))
                start = None
        return out

    def crashes(self) -> list:
        return [e for e in self.recording.entries if e[1].startswith("crash_")]


def _is_hello(data):
    return data == protocol.encode_hello(False) or data == protocol.encode_hello(True)


class FakeLink:
    """A UART on a fake clock: bytes for the µC are delivered at set times; what the µC writes
    is kept in ``written`` as ``(t_us, bytes)`` and passed to ``peer(link, data)`` if given."""

    def __init__(self, clock, peer=None):
        self.clock = clock
        self.peer = peer
        self.written = []
        self._inbox = []  # (deliver_at_us, bytes), in order of delivery time
        self._ready = bytearray()

    def deliver(self, data, at_us=None) -> None:
        t = self.clock.now_us() if at_us is None else at_us
        self._inbox.append((t, bytes(data)))
        self._inbox.sort(key=lambda item: item[0])

    def _collect(self):
        now = self.clock.now_us()
        while self._inbox and self._inbox[0][0] <= now:
            self._ready.extend(self._inbox.pop(0)[1])

    def any(self) -> int:
        self._collect()
        return len(self._ready)

    def read(self, n=-1):
        self._collect()
        if not self._ready:
            return None
        if n is None or n < 0 or n >= len(self._ready):
            data = bytes(self._ready)
            self._ready = bytearray()
        else:
            data = bytes(self._ready[:n])
            self._ready = bytearray(self._ready[n:])
        return data

    def write(self, data) -> int:
        data = bytes(data)
        self.written.append((self.clock.now_us(), data))
        if self.peer is not None:
            self.peer(self, data)
        return len(data)

    def sent(self, hellos=True) -> bytes:
        """Everything the µC wrote, joined (``hellos=False``: without its v2 hello frames)."""
        return b"".join(d for _, d in self.written if hellos or not _is_hello(d))


class ScriptedPC:
    """A PC stand-in for ``FakeLink(peer=...)``, on the PC end of ``firmware.link``: receipts
    each shot request after ``receipt_delay_us`` (except the first ``drop_receipts``
    receipts), then sends ``shot`` (a ``protocol.Shot`` or raw frame bytes; None: never)
    ``shot_delay_us`` later, once. ``v2``: announce and speak protocol v2 (False: a seed-only
    PC). Counts the requests it accepted in ``requests`` and the µC's receipts in
    ``receipts``; ``pc`` is its ``link.PcLink``."""

    def __init__(
        self,
        shot=None,
        receipt_delay_us=20000,
        shot_delay_us=300000,
        drop_receipts=0,
        v2=False,
    ):
        from firmware.link import PcLink

        self.shot = shot
        self.receipt_delay_us = receipt_delay_us
        self.shot_delay_us = shot_delay_us
        self.drop_receipts = drop_receipts
        self.receipts = 0
        self.dropped = 0
        self._link = None
        self._now = 0  # the time of the bytes being answered
        self._shot_sent = False
        self.pc = PcLink(self._write, v2=v2, request_cooldown_us=0, receipt_interval_us=0)
        self._delay = receipt_delay_us

    @property
    def requests(self):
        return self.pc.requests

    def _write(self, data):
        receipt = data == protocol.RECEIPT_BYTES or (
            len(data) == protocol.V2_MIN_LENGTH and data[3] == protocol.TYPE_RECEIPT
        )
        if receipt and self.dropped < self.drop_receipts:
            self.dropped += 1
            return
        if self._link is not None:  # else not attached yet: nobody hears it
            self._link.deliver(data, self._now + self._delay)

    def start(self, link):
        """Attach to ``link`` and announce (v2), as a PC opening its port does."""
        self._link = link
        self._now = link.clock.now_us()
        self.pc.start()

    def __call__(self, link, data):
        self._link = link
        self._now = now = link.clock.now_us()
        self._delay = self.receipt_delay_us
        dropped = self.dropped
        for message in self.pc.receive(data, now):
            if message.kind == protocol.KIND_RECEIPT:
                self.receipts += 1
            elif message.kind == protocol.KIND_REQUEST:
                if self.dropped > dropped:  # its receipt was lost: the µC will ask again
                    dropped = self.dropped
                    continue
                if self.shot is not None and not self._shot_sent:
                    self._shot_sent = True
                    self._delay = self.receipt_delay_us + self.shot_delay_us
                    if isinstance(self.shot, bytes):
                        self._write(self.shot)
                    else:
                        shot = self.shot
                        self.pc.send_shot(shot.x, shot.y, shot.angle, shot.power)
                    self._delay = self.receipt_delay_us
        self.receipts += self.pc.stray_receipts
        self.pc.stray_receipts = 0


def build(config=None, start_pose=None, peer=None, emit=None, stop_buttons=2):
    """A controller on a simulated machine, a fake clock and a fake link, ready to ``start()``.

    Returns ``(controller, machine, link, clock)``.
    """
    from firmware.config import make_config
    from firmware.wiring import build_controller

    if config is None:
        config = make_config()
    clock = FakeClock()
    machine = SimMachine(config, clock, start_pose, stop_buttons)
    link = FakeLink(clock, peer)
    if emit is None:
        from firmware.hal import no_events

        emit = no_events
    controller = build_controller(config, clock, link, machine.pins, emit)
    return controller, machine, link, clock
