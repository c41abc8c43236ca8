"""The shot pipeline (seed §2.4, §2.5, §8): shot request → photo → vision → table state → plan →
shot frame → receipt, one request at a time, every step on the live event stream and on disk.

One worker thread runs the jobs, so the system stays batch-sequential (seed §3.1):
- ``mcu``: a shot request (55) the bridge has already receipted. Photo from the camera hub,
  vision, the table-state file written (seed §9.2: the VR → controller hand-over), plan, then the
  shot frame through the bridge until receipted.
- ``frame``: a photo that arrived with no capture request waiting (the phone's upload button, any
  client). It is detected and planned for the dashboard; nothing is sent to the µC.

The dashboard's score-over-angle chart is the plan's own ``sweep`` (no second computation).

Rules (DESIGN.md, seed §8):
- A request arriving while one is in hand (the µC resending, a second press) is receipted by the
  bridge and answered once: by the shot of the request in hand.
- Cancel (seed §2.5): the µC receipts and ignores a shot that arrives after cancel; the pipeline
  also checks, right before sending, that the request in hand was not cancelled meanwhile (the
  cancel route, or the machine's ``cancel`` event), so a slow plan never becomes a late shot.
  A request pressed after a cancel starts afresh even while the cancelled one still plans.
- No shot found, an invalid table state, a silent camera or µC: nothing is sent, the user is told
  (an ``error`` event with the hint), and the µC's own timeout ends its wait (seed §8.2.2).

Faults (issue 15): nothing the worker meets ends it. A write the disk refuses leaves the plan and
the shot going (the store reports its health; results say "not stored"), a photo that cannot be
decoded is not kept, and :meth:`Pipeline.watchdog` (called every second by
``app.server.watchdog``) restarts a worker that died and ends a request in hand for longer than
``request_limit`` seconds, saying why, so that ``busy`` can never stick.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.robot.camera import CameraHub
from app.robot.retry import LinkTimeout
from app.server.calibration import Calibration
from app.server.events import EventHub
from app.server.security import scrub
from app.server.stages import PlannerStage, VisionStage
from app.server.storage import RunStore
from app.server.timeline import Timeline
from physics.errors import BadInput

ERRORS_KEPT = 20  # recent errors shown to a dashboard that connects late
CLOSE_WAIT = 300.0  # s that close() waits for the job running now (a plan on a slow machine)
NO_SHOT_HINT = (
    "the planner found no legal shot worth taking: press cancel on the machine to stop the "
    "request, rearrange or check the table state, then press take-shot again"
)

PLACE_HINT = ("put the cue ball on the spot drawn on the dashboard, then press take shot: the "
              "photo confirms the placement (or the plan is remade from where the ball lies)")
INTERNAL_HINT = "this is a bug in poolbot; the traceback is in the server log"
CONFIRM_HINT = ("check the balls drawn over the photo, correct a misread one, then confirm the "
                "shot within the wait; press take-shot again to photograph the table afresh")
REQUEST_LIMIT = 300.0  # s a request may stay in hand before the watchdog ends it
NOT_STORED = "not stored: {detail}"


@dataclass
class Request:
    """The request in hand: a shot request (``mcu``) or a photo planned for the dashboard."""

    number: int
    kind: str  # "mcu" or "frame"
    since: float
    cancelled: str | None = None  # why it must not be sent, once cancelled

# (x, y, angle, power, on_sent(attempt)) → attempts until receipted
ShotSender = Callable[..., int]


class Pipeline:
    def __init__(
        self,
        hub: EventHub,
        store: RunStore,
        camera: CameraHub,
        vision: VisionStage,
        planner: PlannerStage,
        send_shot: ShotSender | None = None,
        game: Callable[[], tuple[str, object]] = lambda: ("open", None),
        request_limit: float = REQUEST_LIMIT,
    ):
        self.hub = hub
        self.store = store
        self.camera = camera
        self.vision = vision
        self.planner = planner
        self.send_shot = send_shot
        self.game = game  # → (group, game record) for the next plan
        self.request_limit = request_limit
        self.game_keeper = None  # app.server.game.GameKeeper: the robot's turns of a game
        self.confirmation = None  # app.server.confirmation.Confirmation: confirm-before-shot
        self._jobs: queue.Queue = queue.Queue()
        self._hand_lock = threading.Lock()
        self._hand: Request | None = None  # from a request's arrival to its end
        self._numbers = itertools.count(1)
        self._thread: threading.Thread | None = None
        self._closing = False
        self.last_plan: dict | None = None
        self.last_plan_run: str | None = None  # its run, e.g. "0004-mcu" or "0005-api"
        self.last_detection: dict | None = None
        self.last_photo: str | None = None  # file name of the last annotated photo
        self.timeline: Timeline | None = None
        self.errors: deque[dict] = deque(maxlen=ERRORS_KEPT)
        self._current: str | None = None  # kind of the job running now
        # Shot records (issue 12): the table state of every photo, the shot of every receipt.
        self.calibration = Calibration(hub, store, planner)
        hub.listen(self._on_event)

    # -- control ----------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._work, name="pipeline", daemon=True)
        self._thread.start()

    def cancel(self, reason: str = "cancel was pressed") -> bool:
        """The shot request in hand must not be sent (seed §2.5); True if there was one."""
        with self._hand_lock:
            req = self._hand
            if req is None or req.kind != "mcu" or req.cancelled:
                return False
            req.cancelled = reason
        self.hub.publish("request", state="cancelled", detail=f"{reason}: no shot will be sent")
        return True

    def watchdog(self, now: float | None = None) -> str | None:
        """Put the pipeline back to idle if it is stuck; returns why it acted, or None."""
        if self._closing or self._thread is None:
            return None
        now = time.monotonic() if now is None else now
        why = None
        if not self._thread.is_alive():
            why = "the pipeline's worker had stopped: it was restarted"
            self._thread = threading.Thread(target=self._work, name="pipeline", daemon=True)
            self._thread.start()
        with self._hand_lock:
            req = self._hand
            stuck = req is not None and now - req.since > self.request_limit
            if req is not None and (stuck or why):
                req.cancelled = req.cancelled or "the watchdog ended it"
                self._hand = None
        if stuck:
            why = (f"request {req.number} was in hand for more than {self.request_limit:.0f} s:"
                   " the pipeline is idle again")
        if why:
            self._error(None, "watchdog", why, "press take-shot again; if it recurs, the server "
                        "log says which stage hung")
        return why

    def close(self, timeout: float = CLOSE_WAIT) -> None:
        """Drop the jobs still waiting, let the one running finish (a plan cannot be
        interrupted: the interpreter must not exit while it runs), then stop."""
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                break
            if job is not None:
                self._end(job[1] if job[0] == "mcu" else job[1][0])  # a request that won't run
        self._closing = True
        self._jobs.put(None)
        if self._thread is not None:
            self._thread.join(timeout=timeout)
        self.calibration.close()

    @property
    def busy(self) -> bool:
        return self._hand is not None

    @property
    def idle(self) -> bool:
        """No job running or waiting."""
        return self._current is None and self._jobs.empty() and not self.busy

    def shot_request(self) -> bool:
        """A receipted 55 from the µC; False if it joins the request already in hand."""
        with self._hand_lock:
            if self._hand is not None and not self._hand.cancelled:
                joined = True
            else:
                joined = False
                self._hand = Request(next(self._numbers), "mcu", time.monotonic())
                self._jobs.put(("mcu", self._hand))
        if joined:
            self.hub.publish("request", state="joined",
                             detail="a request is in hand: it is answered once")
        return not joined

    def frame(self, data: bytes) -> str:
        """A photo from a camera: ``capture`` (answers a capture request), ``plan`` (planned for
        the dashboard) or ``stored`` (kept only: a request is in hand)."""
        if self.camera.submit_frame(data):
            return "capture"
        with self._hand_lock:
            free = self._hand is None
            if free:
                self._hand = Request(next(self._numbers), "frame", time.monotonic())
                self._jobs.put(("frame", (self._hand, data)))
        if free:
            return "plan"
        self.store.save_photo(self.store.next_item("frame"), data)
        return "stored"

    def _end(self, req: Request | None) -> None:
        with self._hand_lock:
            if req is not None and self._hand is req:
                self._hand = None

    def _on_event(self, event: dict) -> None:
        if event.get("type") == "robot" and event.get("event") == "cancel":
            self.cancel("cancel was pressed on the machine")

    # -- synchronous stages, shared with the HTTP routes ------------------------------------
    def detect_photo(self, data: bytes, item: str) -> tuple[np.ndarray, dict]:
        """Photo bytes → (table state, detection JSON); stores photo, detection, state (a photo
        that cannot be decoded is refused and not kept; one the disk refuses is not stored)."""
        with self.vision.analyses:  # a bound on decoded images in memory at once
            image = self.vision.decode(data)
            stored = self.store.save_photo(item, data) is not None
            try:
                balls, found, preview = self.vision.detect(image)
            except BadInput as exc:
                self._show_photo(item, getattr(exc, "preview", None),
                                 getattr(exc, "detection", None))
                raise
            del image
        self._show_photo(item, preview, found)
        stored &= self.store.save_json(item, "detection", found) is not None
        stored &= self.store.save_state(item, balls) is not None
        if not stored:
            found["warnings"] = [*found.get("warnings", []), self._not_stored()]
        return balls, found

    def _not_stored(self) -> str:
        return NOT_STORED.format(detail=self.store.health.detail or "the disk refused the write")

    def plan_state(self, balls: np.ndarray, item: str, group: str | None = None) -> dict:
        """Table state → plan object; stores it and shows it on the dashboard."""
        default_group, record = self.game()
        group = group or default_group
        plan = self.planner.plan(balls, group, record)
        if self.store.save_json(item, "plan", plan) is None:
            plan["warnings"] = [*plan.get("warnings", []), self._not_stored()]
        self.last_plan = plan
        self.last_plan_run = item
        self.hub.publish("plan", run=item, plan=plan)
        return plan

    def plan_turn(self, balls: np.ndarray, item: str) -> dict:
        """The robot's turn of a game (``app.server.game``): plan, store, show."""
        plan = self.game_keeper.plan_turn(balls, item, self.planner)
        self.store.save_json(item, "plan", plan)
        self.last_plan = plan
        self.hub.publish("plan", run=item, plan=plan)
        return plan

    # -- the worker ---------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            kind, data = job
            self._current = kind
            req = data if kind == "mcu" else data[0] if kind == "frame" else None
            try:
                if kind == "mcu":
                    self._run_request(req)
                else:
                    self._run_frame(data[1])
            except Exception as exc:  # a bug must not kill the worker: show it, keep serving
                self._error(None, "internal", scrub(f"{type(exc).__name__}: {exc}"),
                            INTERNAL_HINT)
                traceback.print_exc()
            finally:
                self._current = None
                self._end(req)

    def _run_request(self, req: Request) -> None:
        item = self.store.next_item("mcu")
        tl = self._new_timeline(item, "mcu")
        tl.finish("request", attempts=1)
        self._publish_timeline()
        try:
            tl.begin("photo")
            self._publish_timeline()
            data, attempts = self.camera.request_frame()
            tl.finish("photo", attempts=attempts)
            self._publish_timeline()
            if self._cancelled(tl, req, "vision"):
                return
            shot = self._vision_and_plan(tl, item, data, req)
            if shot is None:
                return
            if self._cancelled(tl, req, "sent"):  # right before sending (seed §2.5)
                return
            if self.send_shot is None:
                tl.finish("sent", "error", detail="no µC link")
                raise LinkTimeout("mcu", "there is no µC link to send the shot to",
                                  hint="start the server with --serial URL")
            tl.begin("sent")

            def sent(attempt: int) -> None:
                if attempt == 1:
                    tl.finish("sent")
                    tl.begin("receipt")
                    self._publish_timeline()

            attempts = self.send_shot(shot["x"], shot["y"], shot["angle"], int(shot["power"]),
                                      on_sent=sent)
            tl.finish("sent", attempts=attempts)
            tl.stages["sent"].end = tl.stages["receipt"].start
            tl.finish("receipt", attempts=attempts)
            tl.outcome = "sent"
            self.calibration.sent(shot, item)
        except LinkTimeout as exc:
            stage = "photo" if exc.link == "camera" else "receipt"
            self._fail(tl, stage, exc.to_json())
        except Exception as exc:
            self._internal(tl, exc)
        finally:
            tl.skip(*tl.stages)
            self._publish_timeline()

    def _cancelled(self, tl: Timeline, req: Request, stage: str) -> bool:
        """True (and the timeline says so) when ``req`` was cancelled: nothing is sent."""
        if not req.cancelled:
            return False
        tl.finish(stage, "skipped", detail=req.cancelled)
        tl.outcome = "cancelled"
        self.hub.publish("request", state="not_sent", run=tl.run,
                         detail=f"{req.cancelled}: the shot was not sent")
        return True

    def _run_frame(self, data: bytes) -> None:
        item = self.store.next_item("frame")
        tl = self._new_timeline(item, "frame")
        tl.skip("request")
        tl.finish("photo")
        try:
            if self._vision_and_plan(tl, item, data) is not None:
                tl.outcome = "planned"
        except Exception as exc:
            self._internal(tl, exc)
        finally:
            tl.skip(*tl.stages)
            self._publish_timeline()

    def _vision_and_plan(self, tl: Timeline, item: str, data: bytes,
                         req: Request | None = None) -> dict | None:
        """Vision then plan; the shot to send, or None (the user has been told why)."""
        tl.begin("vision")
        self._publish_timeline()
        try:
            balls, _ = self.detect_photo(data, item)
        except BadInput as exc:
            self._fail(tl, "vision", exc.to_json())
            return None
        self.calibration.seen(balls, item)
        tl.finish("vision")
        tl.begin("plan")
        self._publish_timeline()
        try:
            if self.game_keeper is not None and tl.source == "mcu":
                plan = self.plan_turn(balls, item)
            else:
                plan = self.plan_state(balls, item)
        except BadInput as exc:
            self._fail(tl, "plan", exc.to_json())
            return None
        if plan.get("awaiting_place"):
            tl.finish("plan")
            self._fail(tl, "plan", {"error": "place_cue_ball", "detail": "ball in hand: place "
                                    f"the cue ball at {plan['place']} (drawn on the table)",
                                    "hint": PLACE_HINT}, outcome="place")  # fmt: skip
            return None
        shot = plan.get("shot")
        if shot is None:
            tl.finish("plan", "error", detail="no shot found")
            self._fail(tl, "plan", {"error": "no_shot", "detail": "no shot found for this table",
                                    "hint": NO_SHOT_HINT}, outcome="no_shot")
            return None
        tl.finish("plan")
        self._publish_timeline()
        if tl.source == "mcu" and self.confirmation is not None:  # confirm-before-shot
            plan = self.confirmation.before_shot(
                item, balls, plan, lambda: bool(req and req.cancelled),
                lambda b: self.plan_turn(b, item) if self.game_keeper is not None
                else self.plan_state(b, item))
            shot = None if plan is None else plan.get("shot")
            if shot is None:
                self._fail(tl, "sent", {"error": "not_confirmed", "detail": "the shot was not "
                                        "confirmed on the dashboard, so it was not sent",
                                        "hint": CONFIRM_HINT}, outcome="not_confirmed")
        return shot

    # -- reporting ------------------------------------------------------------------------------
    def _new_timeline(self, item: str, source: str) -> Timeline:
        self.timeline = Timeline(item, source)
        return self.timeline

    def _publish_timeline(self) -> None:
        if self.timeline is not None:
            self.hub.publish("timeline", timeline=self.timeline.to_json())

    def _fail(self, tl: Timeline, stage: str, error: dict, outcome: str = "error") -> None:
        for s in tl.stages.values():
            if s.state == "running" or s.name == stage and s.state == "pending":
                tl.finish(s.name, "error", detail=error.get("detail", ""))
        tl.outcome = outcome
        self._error(tl.run, stage, error["detail"], error.get("hint", ""), error.get("error"))

    def _internal(self, tl: Timeline, exc: Exception) -> None:
        """A bug in a stage: the run ends as an error the user sees, the server keeps serving."""
        stage = next((s.name for s in tl.stages.values() if s.state == "running"), "plan")
        detail = scrub(f"{type(exc).__name__}: {exc}")
        self._fail(tl, stage, {"error": "internal", "detail": detail,
                               "hint": INTERNAL_HINT})
        traceback.print_exc()

    def report(self, stage: str, detail: str, hint: str, code: str) -> None:
        """An error of the server's own (storage, watchdog) in the dashboard's error list."""
        self._error(None, stage, detail, hint, code)

    def _error(self, run: str | None, stage: str, detail: str, hint: str,
               code: str | None = None) -> None:
        err = {"run": run, "stage": stage, "error": code or "error", "detail": detail,
               "hint": hint, "time": time.time()}
        self.errors.append(err)
        self.hub.publish("error", **err)

    def _show_photo(self, item: str, preview: bytes | None, found: dict | None) -> None:
        if found is not None:
            found["run"] = item  # the correction view corrects this run's state
        if preview:
            saved = self.store.save_jpeg(item, "detections", preview)
            self.last_detection = found
            if saved is None:  # the disk refused it: the detection is still shown
                self.last_photo = None
                self.hub.publish("photo", run=item, url=None, detection=found)
                return
            self.last_photo = saved.name
            self.hub.publish("photo", run=item, url=f"/api/photo/{saved.name}", detection=found)

