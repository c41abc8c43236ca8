"""The two computing stages of the pipeline, as the server uses them: vision and planner.

:class:`VisionStage` — photo bytes → validated table state, the detection as JSON and a
downscaled photo with the detections drawn on it (the dashboard's "last photo").
:class:`PlannerStage` — table state → plan object, one plan at a time (a lock: the planner is one
big batch computation that already uses every core), warmed at start so the first shot is fast.

Warm-up: JAX's persistent compilation cache is switched on (``physics.simulator``'s folder,
``~/.cache/poolbot-jax`` or ``POOLBOT_JAX_CACHE``, shared with ``poolbot plan``), so a restarted
server loads the compiled planner from disk instead of compiling it again, and one plan is made
on the table, which compiles or loads every kernel a real plan will use.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from app.jsonable import plain
from physics.errors import BadInput
from physics.params import Params

PREVIEW_WIDTH = 960  # px, width of the annotated photo sent to the dashboard
PREVIEW_QUALITY = 80  # JPEG quality of that photo

def enable_compilation_cache(cache_dir: str | Path | None = None) -> None:
    """JAX's persistent compilation cache (``physics.simulator``'s; None: its default folder)."""
    from physics.jaxconfig import enable_compilation_cache as enable

    enable(None if cache_dir is None else str(cache_dir))


class VisionStage:
    def __init__(self, params: Params):
        self.params = params

    def decode(self, data: bytes):
        """Encoded photo → BGR image; :class:`BadInput` for bytes that are not an image."""
        import vision

        return vision.decode_image(data, self.params.camera.max_image_pixels)

    def detect(self, image) -> tuple[np.ndarray, dict, bytes]:
        """Image → (validated (16, 2) table state, detection JSON, annotated preview JPEG).

        A failed detection raises the vision stage's :class:`BadInput` with ``preview`` (the
        photo as it came) attached, so that the user sees what the camera saw."""
        import vision

        try:
            detection = vision.detect(image, self.params)
        except BadInput as exc:
            exc.preview = _preview(image)  # type: ignore[attr-defined]
            raise
        found = plain(detection.to_json())
        found["corners"] = plain(detection.corners)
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
    def __init__(self, params: Params, cache_dir: str | Path | None = None):
        self.params = params
        self.cache_dir = cache_dir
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
            enable_compilation_cache(self.cache_dir)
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

    def plan(self, balls: np.ndarray, group: str = "open", game=None) -> dict:
        """The plan object (DESIGN.md) for this table state; ``shot`` is None if none found."""
        import physics

        with self.lock:
            result = physics.plan(balls, group=group, params=self.params, game=game)
        return plain(result.to_json())
