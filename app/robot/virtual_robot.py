"""The virtual robot: the whole machine in software, for ``poolbot serve`` with no hardware.

- **µC**: the real firmware on its simulated machine (``firmware.host.HostRobot``), in real time
  (or ``time_scale`` × faster), talking over a real serial link: a pair of pseudo-terminals
  joined back to back (``firmware.host.PtyLink``). The firmware opens one end, the server's
  bridge opens the other (``port_url``) with pyserial, exactly as it would open a board.
- **Buttons**: ``press("move" | "cancel" | "shot")`` presses the simulated machine's buttons;
  ``press("rack")`` is the table's "new rack" control.
- **Camera**: ``photo()`` renders the simulated table with the synthetic camera
  (``vision.render``) and encodes it as JPEG, as a phone would send it.
- **Table**: when the firmware reports ``shot_executed``, the shot the machine actually placed
  (its quantised angle) is played on the table by the physics with execution noise
  (``physics.noise.executed``: aim and speed errors, 1 σ), balls that drop leave the table,
  a pocketed cue ball is put back on the head spot (``physics.layouts.respot_cue``), and the
  game record (``physics.game.GameRecord``) observes the new table: groups, the eight, the
  result. When the game is over (the eight ball dropped) a fresh rack is broken. A new rack is
  broken by a hard shot from behind the head string at the apex, with the same noise.

Decisions: the virtual robot plays alone (no opponent), so every shot is the robot's visit.
With ``time_scale`` > 1 the machine moves faster than life but keeps its protocol timeouts in
real seconds.
"""

from __future__ import annotations

import math
import threading
import time
from typing import TYPE_CHECKING

import numpy as np

from app.shot_paths import shot_paths
from physics import layouts, noise, table_state
from physics.params import Params

if TYPE_CHECKING:  # the hub's type only: the robot's parts do not import the server
    from app.server.events import EventHub

BUTTONS = ("move", "cancel", "shot", "stop")
JPEG_QUALITY = 90
PRESS_HOLD_S = 0.25  # s of real time a virtual button is held down
MIN_HOLD_US = 100_000  # µs of machine time, the firmware host's own press
# The virtual camera's frame: a phone's video-frame size, what the camera page sends too; the
# full 12 MP still of params.camera takes seconds to render on a small PC.
PHOTO_WIDTH, PHOTO_HEIGHT = 1280, 960
BREAK_POWER = 3
BREAK_AIM_SPREAD = 0.01  # m, sideways jitter of the break's aim point on the apex ball
CLOSE_WAIT = 120.0  # s that close() waits for a stroke being played

def firmware_config(params: Params, time_scale: float = 1.0):
    """The firmware's config for a machine running ``time_scale`` × faster than life.

    Motion is sped up, but the protocol's timeouts stay in real seconds — the PC on the other end
    of the link runs in real time — so they are scaled up by ``time_scale`` in machine time (the
    frame timeout too: a frame split over two reads may arrive a few real ms apart)."""
    from firmware.config import DEFAULTS
    from firmware.host import config_from_params

    return config_from_params(params, {
        "receipt_timeout": params.serial.receipt_timeout * time_scale,
        "shot_timeout": DEFAULTS["shot_timeout"] * time_scale,
        "frame_timeout": DEFAULTS["frame_timeout"] * time_scale,
    })

def press_held(host, button: str, time_scale: float = 1.0) -> None:
    """Press a button of a ``firmware.host.HostRobot`` for a finger's press in real time,
    however fast its machine runs: the firmware counts a press only once it has read it down
    for its debounce time, and a press of a few ms of real time (100 ms of machine time at 20×)
    is missed whenever the firmware's thread is not scheduled in that window."""
    hold_us = max(MIN_HOLD_US, int(PRESS_HOLD_S * 1e6 * time_scale))
    host.machine.press(button, hold_us=hold_us)

class VirtualGame:
    """The virtual robot's game: ``physics.game.GameRecord`` (groups, the eight, the result)
    fed with every table state its shots leave, plus what the dashboard shows."""

    def __init__(self, rules: str, racks: int = 0):
        from physics.game import GameRecord

        self.record = GameRecord(rules=rules)
        self.racks = racks
        self.pots = 0
        self.fouls = 0
        self.last = ""

    @property
    def group(self) -> str:
        return self.record.group

    def to_json(self) -> dict:
        return {**self.record.to_json(), "racks": self.racks, "pots": self.pots,
                "fouls": self.fouls, "last": self.last}

class VirtualRobot:
    def __init__(self, hub: EventHub, params: Params, seed: int | None = None,
                 time_scale: float = 1.0):
        self.hub = hub
        self.params = params
        self.time_scale = time_scale
        self.rng = np.random.default_rng(seed)
        self.game_record = VirtualGame(params.planner.game)
        self._lock = threading.Lock()
        self.balls = layouts.rack(params, self.rng)
        self.link = None
        self.machine = None
        self.state = "off"
        self.shots_played = 0
        self._played = threading.Condition()
        self._threads: list[threading.Thread] = []  # strokes being played, racks being broken
        self._closed = False
        self._rack_lock = threading.Lock()
        self._racks_wanted = 0  # "new rack" presses not yet served: 0, 1 (running) or 2 (queued)
        # Told of every stroke played, ``on_played(what, before, out, after)`` (the server's
        # game keeper: the robot's shot of a game against a person judged at once).
        self.on_played = None

    # -- life cycle --------------------------------------------------------------------------
    @property
    def port_url(self) -> str:
        return self.link.paths[1]

    def start(self) -> None:
        from firmware.host import HostRobot, PtyLink

        self.link = PtyLink()
        self.machine = HostRobot(
            self.link.paths[0], firmware_config(self.params, self.time_scale), self._on_event,
            time_scale=self.time_scale, baudrate=self.params.serial.baudrate,
        )
        self.machine.start()

    def close(self, timeout: float = CLOSE_WAIT) -> None:
        """Stop the machine, wait for the strokes being played (the physics cannot be
        interrupted: the interpreter must not exit in the middle of one), close the link."""
        self._closed = True
        if self.machine is not None:
            self.machine.stop()
        deadline = time.monotonic() + timeout
        for thread in list(self._threads):
            thread.join(max(0.0, deadline - time.monotonic()))
        if self.link is not None:
            self.link.close()

    def _spawn(self, target, *args, name: str) -> None:
        if self._closed:
            return
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        thread.start()

    # -- the controls -------------------------------------------------------------------------
    def press(self, button: str) -> None:
        if button == "rack":
            self.new_rack()
            return
        if button not in BUTTONS:
            raise ValueError(f"unknown button {button!r}")
        press_held(self.machine, button, self.time_scale)

    def new_rack(self) -> None:
        """The "new rack" control: one rack broken at a time and one more queued at most (a
        hundred presses are two racks, not a hundred threads)."""
        with self._rack_lock:
            if self._racks_wanted >= 2:
                return
            self._racks_wanted += 1
            if self._racks_wanted == 2:
                return  # the running thread breaks it next
        self._spawn(self._rack_worker, name="new-rack")

    def _rack_worker(self) -> None:
        while True:
            try:
                self.break_rack()
            except Exception as exc:  # a failed stroke is reported; the control keeps working
                self.hub.publish("robot", event="error", code="rack_failed",
                                 detail=f"the new rack failed: {type(exc).__name__}")
            with self._rack_lock:
                self._racks_wanted -= 1
                if self._racks_wanted == 0 or self._closed:
                    self._racks_wanted = 0
                    return

    def status(self) -> dict:
        with self._lock:
            balls = table_state.to_json(self.balls)
        return {"state": self.state, "balls": balls, "shots_played": self.shots_played,
                "time_scale": self.time_scale}

    def game(self) -> tuple[str, object]:
        """(group, game record) for the planner."""
        return self.game_record.group, self.game_record.record

    def game_json(self) -> dict:
        return self.game_record.to_json()

    # -- the camera -----------------------------------------------------------------------------
    def photo(self) -> bytes:
        """The synthetic camera's photo of the table as it is now, JPEG."""
        import cv2

        import vision

        with self._lock:
            balls = self.balls.copy()
        image = vision.render(balls, self.params, seed=int(self.rng.integers(2**31)),
                              width=PHOTO_WIDTH, height=PHOTO_HEIGHT)
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise RuntimeError("the virtual camera could not encode its photo")
        return buf.tobytes()

    # -- the table ------------------------------------------------------------------------------
    def break_rack(self) -> None:
        """Rack the balls and break them with a hard shot at the apex ball."""
        balls = layouts.rack(self.params, self.rng)
        apex = balls[np.nanargmin(np.where(np.arange(16) > 0, balls[:, 0], np.inf))]
        aim = apex + np.array([0.0, self.rng.uniform(-BREAK_AIM_SPREAD, BREAK_AIM_SPREAD)])
        d = aim - balls[0]
        angle = math.atan2(d[1], d[0]) % (2 * math.pi)
        with self._lock:
            self.balls = balls
            self.game_record = VirtualGame(self.params.planner.game, self.game_record.racks + 1)
            self.game_record.record.observe(balls, "break")
        self._play(angle, self.params.power_speed(BREAK_POWER), "break")

    def _on_event(self, kind: str, data: dict) -> None:
        if kind == "state":
            self.state = data.get("state", self.state)
        self.hub.publish("robot", event=kind, **data)
        if kind == "shot_executed":
            placed = data.get("placed") or [data["x"], data["y"], data["angle"]]
            angle = float(placed[2]) if len(placed) > 2 else float(data["angle"])
            speed = self.params.power_speed(int(data["power"]))
            self._spawn(self._play, angle, speed, "shot", name="play-shot")

    def _play(self, angle: float, speed: float, what: str) -> None:
        """Play one stroke on the table with execution noise, then publish the new table."""
        import physics
        from physics import rules

        angle, speed = noise.executed(angle, speed, self.params.noise, self.rng)
        with self._lock:
            before = self.balls.copy()
        out = physics.simulate(before, np.array([angle]), np.array([speed]), self.params,
                               paths=True)  # the dashboard replays what really happened
        final, pocket = np.asarray(out.final[0]), np.asarray(out.pocket[0])
        pocketed = [int(b) for b in np.flatnonzero(pocket >= 0)]
        game_rules = rules.get(self.game_record.record.rules)
        present = ~np.isnan(before[:, 0])
        record = self.game_record
        verdict = game_rules.judge(out, present, record.group, self.params)
        foul = bool(verdict.foul[0]) and what != "break"
        detail = f"{what}: " + (
            "pocketed " + ", ".join(str(b) for b in pocketed) if pocketed else "nothing dropped")
        if 0 in pocketed:
            final = layouts.respot_cue(final, self.params)
            detail += "; cue ball back on the head spot"
        with self._lock:
            self.balls = final
            record.record.observe(final, "robot" if what == "shot" else "break", foul)
            record.fouls += int(foul)
            record.pots += sum(1 for b in pocketed if b != 0) if what == "shot" else 0
            record.last = detail
            self.shots_played += 1
        fc = int(out.first_contact[0])
        self.hub.publish("table", balls=table_state.to_json(final), detail=detail,
                         pocketed=pocketed, foul=foul, game=record.to_json(),
                         first_contact=fc if fc >= 0 else None, before=table_state.to_json(before),
                         paths=shot_paths(out))
        if self.on_played is not None:
            try:
                self.on_played(what, before, out, final)
            except Exception as exc:  # the table keeps playing; the listener's fault is shown
                self.hub.publish("robot", event="error", code="played_failed",
                                 detail=f"the stroke's listener failed: {type(exc).__name__}")
        with self._played:
            self._played.notify_all()
        if record.record.result is not None:
            result = record.record.result
            self.hub.publish("robot", event="game_over",
                             detail=f"the eight ball dropped (game {result}): a fresh rack is "
                             "broken")
            self.break_rack()

    def set_table(self, balls: np.ndarray) -> None:
        """Lay out the table by hand (a new game from this position)."""
        balls = table_state.validate(balls, self.params)
        with self._lock:
            self.balls = balls.copy()
            self.game_record = VirtualGame(self.params.planner.game, self.game_record.racks)
            self.game_record.record.observe(balls, "robot")
        self.hub.publish("table", balls=table_state.to_json(balls), detail="table laid out",
                         pocketed=[], foul=False, game=self.game_record.to_json())

    def wait_played(self, count: int, timeout: float) -> bool:
        """Block until ``shots_played >= count`` (tests, benchmark)."""
        with self._played:
            return self._played.wait_for(lambda: self.shots_played >= count, timeout)
