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

import threading

from app.robot.bridge import MicroBridge
from app.robot.camera import CameraHub
from app.server.events import EventHub
from app.server.game import GameKeeper
from app.server.pipeline import Pipeline
from app.server.settings import Settings
from app.server.stages import PlannerStage, VisionStage
from app.server.storage import RunStore

CLOSE_WAIT = 300.0  # s that close() waits for the planner warm-up still running


class Services:
    def __init__(self, settings: Settings):
        self.settings = settings
        self.params = settings.params
        self.store = RunStore(settings.data_dir)
        self.hub = EventHub(log=self.store.log_event)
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
        self._warm_thread: threading.Thread | None = None

    @classmethod
    def start(cls, settings: Settings) -> Services:
        self = cls(settings)
        try:
            self._start()
        except BaseException:
            self.close()
            raise
        return self

    def _start(self) -> None:
        url = self.settings.serial
        if self.settings.virtual:
            from app.robot.virtual_robot import VirtualRobot

            self.robot = VirtualRobot(self.hub, self.params, seed=self.settings.seed,
                                      time_scale=self.settings.robot_time_scale)
            self.robot.start()
            url = self.robot.port_url
            if self.settings.camera == "virtual":
                self.camera.source = self.robot.photo
        self.bridge = MicroBridge(url, self.hub, self.params, on_request=self.pipeline.shot_request)
        self.pipeline.send_shot = self.bridge.send_shot
        self.pipeline.start()
        self.bridge.start()
        if self.settings.warm_planner:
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

    def wait_warm(self, timeout: float | None = None) -> bool:
        """Block until the warm-up has ended; True if the planner is ready."""
        if self._warm_thread is not None:
            self._warm_thread.join(timeout)
        return self.planner.state == "ready"

    def close(self) -> None:
        """Stop in reverse order. The compute threads (warm-up, pipeline job, strokes on the
        virtual table) are waited for: the interpreter must not exit while JAX runs in one."""
        if self.bridge is not None:
            self.bridge.close()
        self.pipeline.close()
        if self._warm_thread is not None:
            self._warm_thread.join(CLOSE_WAIT)
        if self.robot is not None:
            self.robot.close()
        self.hub.close()
        self.store.close()

    def status(self) -> dict:
        from physics import geometry

        p = self.pipeline
        return {
            "links": {
                "mcu": self.bridge.status() if self.bridge else {"connected": False},
                "camera": self.camera.status(),
            },
            "game": self.robot.game_json() if self.robot else {"group": "open"},
            "match": self.game.to_json(),
            "last_plan": p.last_plan,
            "last_detection": p.last_detection,
            "photo": f"/api/photo/{p.last_photo}" if p.last_photo else None,
            "timeline": p.timeline.to_json() if p.timeline else None,
            "errors": list(p.errors),
            "planner": self.planner.status(),
            "busy": p.busy,
            "virtual": self.robot is not None,
            "robot": self.robot.status() if self.robot else None,
            "auth": self.settings.token is not None,
            "run_folder": str(self.store.root),
            "table": geometry.describe(self.params),  # what the dashboard draws
        }
