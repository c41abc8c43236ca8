"""Everything a running server holds, built and started in order and closed in reverse.

``Services.start(settings)`` opens the run folder, the event hub, the camera hub, the vision and
planner stages, the pipeline, and the µC link: with ``settings.serial`` a real board through
:class:`app.robot.bridge.MicroBridge`; without it the virtual robot (firmware on its simulated
machine behind a pseudo-terminal), whose synthetic camera is the camera unless
``camera == "phone"``. The game against a person (``app.server.game.GameKeeper``) is the
pipeline's for every robot turn, with a real board and the virtual robot alike.
The planner warm-up runs on its own thread so the server answers at once; the pipeline's first
plan simply waits for the planner lock.
"""

from __future__ import annotations

import sys
import threading

from app.robot.bridge import MicroBridge
from app.robot.camera import CameraHub
from app.server.admission import Admission
from app.server.confirmation import Confirmation
from app.server.events import EventHub
from app.server.game import GameKeeper
from app.server.pipeline import Pipeline
from app.server.security import scrub
from app.server.settings import Settings
from app.server.stages import PlannerStage, VisionStage
from app.server.storage import Disk, RunStore, StorageHealth
from app.server.watchdog import Watchdog

CLOSE_WAIT = 300.0  # s that close() waits for the planner warm-up still running
# Python's GIL switch interval while a server runs (default 5 ms): the event loop that answers the
# robot's controls then waits about 1 ms, not 5, behind a planner thread for each turn
# (``poolbot bench load``: cancel p50 18 → 9.5 ms under 100 queued plans, loaded machine).
SWITCH_INTERVAL = 0.001
STORAGE_HINT = ("free space on the data disk (or start with --data on another disk); the robot "
                "keeps playing, and the server retries every second")


class Services:
    def __init__(self, settings: Settings, disk: Disk | None = None):
        self.settings = settings
        self.params = settings.params
        self.store = RunStore(settings.data_dir, disk=disk, retention=settings.retention)
        self.hub = EventHub(log=self.store.log_event)
        self.store.on_health = self._storage_changed
        self.admission = Admission(settings.plan_queue)
        self.robot = None
        self.bridge: MicroBridge | None = None
        self.camera = CameraHub(self.hub, self.params)
        self.vision = VisionStage(self.params)
        # The virtual robot plays alone: the table comes back after a miss (practice mode).
        plans = self.params.with_values({"planner": {"practice": True}}) if settings.virtual \
            else self.params  # fmt: skip
        self.planner = PlannerStage(plans)
        self.pipeline = Pipeline(self.hub, self.store, self.camera, self.vision, self.planner)
        self.game = GameKeeper(self.store, self.hub, self.params)  # the game against a person
        self.pipeline.game_keeper = self.game
        self.pipeline.game = self.game.planning  # a real board too: the match's group
        # confirm-before-shot: on with a real board, off with the virtual robot (confirmation.py)
        self.confirmation = Confirmation(self.hub, self.store, self.params, not settings.virtual)
        self.pipeline.confirmation = self.confirmation
        self._warm_thread: threading.Thread | None = None
        self.watchdog = Watchdog(self.pipeline, self.store)

    @classmethod
    def start(cls, settings: Settings, disk: Disk | None = None) -> Services:
        """Built and started; ``disk`` replaces the store's file operations (fault tests)."""
        self = cls(settings, disk)
        try:
            self._start()
        except BaseException:
            self.close()
            raise
        return self

    def _start(self) -> None:
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL))
        url = self.settings.serial
        if self.settings.virtual:
            from app.robot.virtual_robot import VirtualRobot

            self.robot = VirtualRobot(self.hub, self.params, seed=self.settings.seed,
                                      time_scale=self.settings.robot_time_scale)
            self.robot.on_played = self.game.played  # the robot's shots judged as played
            self.robot.start()
            url = self.robot.port_url
            if self.settings.camera == "virtual":
                self.camera.source = self.robot.photo
        self.bridge = MicroBridge(url, self.hub, self.params, on_request=self.pipeline.shot_request)
        self.pipeline.send_shot = self.bridge.send_shot
        self.pipeline.start()
        self.bridge.start()
        self.watchdog.start()
        if self.settings.warm_planner:
            _preload()
            self._warm_thread = threading.Thread(target=self._warm, name="warm", daemon=True)
            self._warm_thread.start()

    def _warm(self) -> None:
        from physics.layouts import rack

        self.hub.publish("planner", state="warming")
        try:
            if self.robot is not None:
                self.robot.break_rack()  # also compiles the simulator's smallest batch
                balls = self.robot.balls
                # The camera and vision too: their first call loads and initialises codecs.
                try:
                    self.vision.detect(self.vision.decode(self.robot.photo()))
                except Exception:  # a photo that cannot be read now is reported when it matters
                    pass
            else:
                balls = rack(self.params)
            seconds = self.planner.warm(balls)
        except Exception as exc:
            self.hub.publish("planner", state="failed", detail=str(exc))
            return
        self.hub.publish("planner", state="ready", seconds=seconds)

    def _storage_changed(self, health: StorageHealth) -> None:
        """The data disk's state, on the event stream and, when it fails, in the errors."""
        self.hub.publish("storage", **health.to_json())
        if health.state != "ok":
            self.pipeline.report("storage", health.detail, STORAGE_HINT, "storage_" + health.state)

    def wait_warm(self, timeout: float | None = None) -> bool:
        """Block until the warm-up has ended; True if the planner is ready."""
        if self._warm_thread is not None:
            self._warm_thread.join(timeout)
        return self.planner.state == "ready"

    def close(self) -> None:
        """Stop in reverse order. The compute threads (warm-up, pipeline job, strokes on the
        virtual table) are waited for: the interpreter must not exit while JAX runs in one."""
        self.admission.close()
        self.watchdog.close()
        if self.bridge is not None:
            self.bridge.close()
        self.pipeline.close()
        if self._warm_thread is not None:
            self._warm_thread.join(CLOSE_WAIT)
        if self.robot is not None:
            self.robot.close()
        self.hub.close()
        self.store.close()

    def scoring(self) -> dict:
        """The planner's score weights, for the dashboard's score scale."""
        w = self.planner.params.planner
        return {"pot": w.weight_pot, "foul": w.weight_foul, "scratch": w.weight_scratch,
                "win": w.weight_win, "loss": w.weight_loss, "position": w.weight_position,
                "practice": bool(w.practice)}

    def status(self) -> dict:
        from physics import geometry

        p = self.pipeline
        return {
            "links": {
                "mcu": _no_paths(self.bridge.status()) if self.bridge else {"connected": False},
                "camera": self.camera.status(),
            },
            "game": self.robot.game_json() if self.robot else {"group": "open"},
            "match": self.game.to_json(),
            "last_plan": p.last_plan,
            "last_plan_run": p.last_plan_run,
            "last_detection": p.last_detection,
            "photo": f"/api/photo/{p.last_photo}" if p.last_photo else None,
            "timeline": p.timeline.to_json() if p.timeline else None,
            "errors": list(p.errors),
            "planner": self.planner.status(),
            "busy": p.busy,
            "storage": self.store.health.to_json(),
            "admission": self.admission.status(),
            "virtual": self.robot is not None,
            "robot": self.robot.status() if self.robot else None,
            "auth": self.settings.token is not None,
            "run": self.store.name,  # the run folder's name, never its path
            "scoring": self.scoring(),
            "table": geometry.describe(self.params),  # what the dashboard draws
        }


def _no_paths(link: dict) -> dict:
    """A link's status as shown: a device path becomes its name (``/dev/ttyUSB0`` → ``ttyUSB0``,
    the virtual robot's pty → ``virtual``), errors lose their paths."""
    link = dict(link)
    url = link.get("url")
    if isinstance(url, str) and url.startswith("/"):
        link["url"] = "virtual" if url.startswith("/dev/pts/") else url.rsplit("/", 1)[-1]
    if isinstance(link.get("error"), str):
        link["error"] = scrub(link["error"])
    return link


def _preload() -> None:
    """Import the planner's and the vision's modules now, before the server answers anything.

    Imported by the warm-up thread instead, their extension modules (jaxlib, scipy, OpenCV) hold
    the interpreter lock for long stretches and the machine's controls wait (``bench load``'s
    "cancel while the planner warms up"); the tracing and compiling that follow release it."""
    import cv2  # noqa: F401

    import physics.planner  # noqa: F401
    import physics.simulator  # noqa: F401
    import vision  # noqa: F401

