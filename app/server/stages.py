"""The two computing stages of the pipeline, as the server uses them: vision and planner.

:class:`VisionStage` — photo bytes → validated table state, the detection as JSON and a
downscaled photo with the detections drawn on it (the dashboard's "last photo").
:class:`PlannerStage` — table state → plan object, one plan at a time (a lock: the planner is one
big batch computation that already uses every core), warmed at start so the first shot is fast.

Warm-up: one plan is made on the table, which compiles every kernel a real plan will use, or
loads it from JAX's persistent compilation cache (``physics.jaxconfig``, shared with ``poolbot
plan``), so that a restarted server does not compile the planner again.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from app import table_input
from app.server.jsonable import plain
from app.shot_paths import shot_paths
from physics.errors import BadInput
from physics.params import Params

PREVIEW_WIDTH = 960  # px, width of the annotated photo sent to the dashboard
PREVIEW_QUALITY = 80  # JPEG quality of that photo
DECODES = 2  # photos decoded at once to check them (each up to max_image_pixels × 3 bytes)
ANALYSES = 2  # photos decoded and detected at once (the pipeline holds one slot per photo)


class VisionStage:
    """Decodes are bounded: the header's pixel count is checked before decoding
    (``camera.max_image_pixels``, default 50 MP), and at most ``DECODES`` checks plus ``ANALYSES``
    detections hold a decoded image at once, so a burst of large uploads waits instead of
    filling the memory."""

    def __init__(self, params: Params):
        self.params = params
        self.analyses = threading.BoundedSemaphore(ANALYSES)
        self._decodes = threading.BoundedSemaphore(DECODES)

    def decode(self, data: bytes):
        """Encoded photo → BGR image; :class:`BadInput` for bytes that are not an image."""
        with self._decodes:
            return table_input.decode_photo(data, self.params)

    def detect(self, image) -> tuple[np.ndarray, dict, bytes]:
        """Image → (validated (16, 2) table state, detection JSON, annotated preview JPEG).

        A failed detection raises the vision stage's :class:`BadInput` with ``preview`` (the
        photo as it came) attached, so that the user sees what the camera saw."""
        import vision

        try:
            detection = table_input.detect(image, self.params)
        except BadInput as exc:
            exc.preview = _preview(image)  # type: ignore[attr-defined]
            raise
        found = plain(detection.to_json())
        found["corners"] = plain(detection.corners)
        found["low_confidence"] = vision.pipeline.LOW_CONFIDENCE  # the dashboard marks these
        found.update(vision.pipeline.overlay(detection, self.params))  # the correction view
        return np.asarray(detection.balls, float), found, _preview(vision.draw(image, detection))


def _preview(image) -> bytes:
    import cv2

    h, w = image.shape[:2]
    if w > PREVIEW_WIDTH:
        image = cv2.resize(image, (PREVIEW_WIDTH, round(h * PREVIEW_WIDTH / w)),
                           interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, PREVIEW_QUALITY])
    return buf.tobytes() if ok else b""


class PlannerStage:
    def __init__(self, params: Params):
        self.params = params
        self.lock = threading.Lock()
        self.state = "cold"  # cold, warming, ready, failed
        self.warm_seconds: float | None = None
        self.error: str | None = None

    def status(self) -> dict:
        return {"state": self.state, "warm_seconds": self.warm_seconds, "error": self.error}

    def warm(self, balls: np.ndarray) -> float:
        """Compile (or load from the cache) and run the planner once; returns the seconds."""
        self.state = "warming"
        t0 = time.perf_counter()
        try:
            self.plan(balls, "open")
            # A plan's small batches (a few candidates on one table state) run on the simulator's
            # small queue, which a plan on a full rack may not have used: compile it too.
            import physics

            physics.simulate(balls, np.zeros(1), np.ones(1), self.params)
        except Exception as exc:
            self.state, self.error = "failed", f"{type(exc).__name__}: {exc}"
            raise
        self.warm_seconds = time.perf_counter() - t0
        self.state = "ready"
        return self.warm_seconds

    def plan(self, balls: np.ndarray, group: str = "open", game=None,
             practice: bool | None = None) -> dict:
        """The plan object (DESIGN.md) for this table state; ``shot`` is None if none found.
        ``practice`` overrides ``planner.practice`` for this plan (False: a game against a
        person, where a miss hands the table over, on the virtual robot too)."""
        import physics

        params = self.params
        if practice is not None and practice != params.planner.practice:
            params = params.with_values({"planner": {"practice": practice}})
        with self.lock:
            result = physics.plan(balls, group=group, params=params, game=game)
            plan = result.to_json()
            self._alternative_paths(balls, plan)
        return plain(plan)

    def _alternative_paths(self, balls: np.ndarray, plan: dict) -> None:
        """Give each runner-up without them its predicted paths (the dashboard draws a runner-up
        clicked), from one simulator batch; ``plan["paths"]``'s form."""
        import physics

        alts = [a for a in plan.get("alternatives") or [] if a.get("paths") is None]
        if not alts or plan.get("paths") is None:
            return
        if plan.get("place") is not None:  # ball in hand: the shots start from the placement
            balls = np.array(balls, float)
            balls[0] = plan["place"]
        angles = np.array([a["shot"]["angle"] for a in alts], float)
        speeds = np.array([self.params.power_speed(int(a["shot"]["power"])) for a in alts])
        out = physics.simulate(balls, angles, speeds, self.params, paths=True)
        for i, alt in enumerate(alts):
            alt["paths"] = shot_paths(out, i)

