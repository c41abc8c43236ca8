"""Admission control: the machine's controls come first, plans queue in bounded order (issue 15).

Three kinds of work, kept apart so that no kind can starve another:

- **Controls** (the robot's buttons: move, cancel, shot, rack, stop) are ``async`` routes with
  ``async`` dependencies that press at once on the event loop (``app.server.routes.robot``),
  never behind a plan or a pool: a cancel is answered in milliseconds however many plans wait.
  What a control must write to a port (the emergency stop over the serial link, which a stalled
  Bluetooth port could block) is handed to its own one-thread control executor
  (:meth:`Admission.control_soon`) and not awaited: the loop never blocks on a port, and the
  answer does not wait for a thread to be scheduled on a loaded machine.
- **Heavy work** (``/api/plan``, ``/api/detect``: decode, vision, plan)
  runs on the heavy executor (:meth:`Admission.heavy`), one plan at a time in arrival order (the
  planner is one batch computation that already uses every core).
- Everything else (status, photos, events) stays on the server's default thread pool, which the
  heavy work no longer fills.
- **Big answers are rendered off the event loop.** A plan's answer holds every ball's path (a
  few hundred kB of JSON); FastAPI would encode a returned dict on the event loop (its
  ``jsonable_encoder``, then the response's render), which under a stream of finishing plans
  held every control for hundreds of ms. :meth:`Admission.heavy_answer` renders the answer to
  JSON bytes on the heavy thread that made it, and :func:`json_answer` does so on the thread
  of a sync route (``/api/status``, which carries the last plan).

:class:`Admission` (with its ASGI :class:`HeavyGateMiddleware`) bounds the heavy requests in
hand: past ``limit`` (running and waiting together) a request is refused at once with 429 and
``Retry-After`` (the seconds the queue ahead of it is expected to take, from the recent
durations), and with 503 while the server is shutting down. The limit is
``Settings.plan_queue`` (``POOLBOT_PLAN_QUEUE``, default 16).
"""

from __future__ import annotations

import asyncio
import functools
import json
import logging
import math
import threading
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor

from starlette.responses import Response

from physics.errors import BadInput
from physics.jsonable import plain

# Camera frames are not gated: they answer the robot's own capture requests (bounded by the
# decode semaphore of app.server.stages).
log = logging.getLogger("poolbot.admission")

HEAVY_PATHS = {"/api/plan", "/api/detect"}
HEAVY_WORKERS = 2  # decode/vision of one upload may overlap the plan of another
DEFAULT_LIMIT = 16
DURATIONS_KEPT = 20  # recent heavy durations behind the Retry-After estimate
RETRY_HINT = "the planner is busy: try again after the seconds in Retry-After"

class Admission:
    """The executors of a running server and the bound on heavy requests in hand."""

    def __init__(self, limit: int = DEFAULT_LIMIT):
        self.limit = limit
        self._heavy = ThreadPoolExecutor(HEAVY_WORKERS, thread_name_prefix="heavy")
        self._controls = ThreadPoolExecutor(1, thread_name_prefix="control")
        self.in_hand = 0
        self.queued = 0  # heavy calls submitted and not yet ended (waiting or running)
        self.refused = 0
        self.closing = False
        self._lock = threading.Lock()
        self._durations: deque[float] = deque(maxlen=DURATIONS_KEPT)

    async def heavy(self, fn, *args, **kwargs):
        """``fn(*args)`` on the heavy executor (plans, decodes, vision), in arrival order; 503
        (``unavailable``) if it was dropped before it started (the server is stopping)."""
        loop = asyncio.get_running_loop()
        future = loop.run_in_executor(self._heavy, functools.partial(fn, *args, **kwargs))
        self.queued += 1  # on the event loop only: no lock needed
        try:
            return await future
        except asyncio.CancelledError:
            if asyncio.current_task().cancelling():  # the request itself was cancelled
                raise
            raise BadInput("the server dropped this request before it started",
                           hint="the server is stopping or was cleared: send it again",
                           code="unavailable") from None
        finally:
            self.queued -= 1

    async def heavy_answer(self, fn, *args, **kwargs) -> Response:
        """:meth:`heavy`, with the answer rendered to JSON on the heavy thread too."""
        return await self.heavy(lambda: json_answer(fn(*args, **kwargs)))

    def control_soon(self, fn, *args) -> Future:
        """``fn(*args)`` on the control executor (no plan ever runs there), now, not awaited;
        an exception it raises is logged."""
        try:
            future = self._controls.submit(fn, *args)
        except RuntimeError:  # the server is stopping: a stop still goes out, on this thread
            future = Future()
            future.set_result(fn(*args))
        future.add_done_callback(_log_failure)
        return future

    def drop_waiting(self) -> int:
        """Drop the heavy work not yet started (its requests end); returns how many waited."""
        old, self._heavy = self._heavy, ThreadPoolExecutor(HEAVY_WORKERS,
                                                           thread_name_prefix="heavy")
        waiting = old._work_queue.qsize()
        old.shutdown(wait=False, cancel_futures=True)
        return waiting

    def close(self) -> None:
        """Refuse new heavy work (503), drop what waits, let what runs finish."""
        self.closing = True
        self._heavy.shutdown(wait=False, cancel_futures=True)
        self._controls.shutdown(wait=False)

    def enter(self) -> bool:
        with self._lock:
            if self.closing or self.in_hand >= self.limit:
                self.refused += 1
                return False
            self.in_hand += 1
            return True

    def leave(self, seconds: float) -> None:
        with self._lock:
            self.in_hand -= 1
            self._durations.append(seconds)

    def retry_after(self) -> int:
        """Seconds until a place is likely free: the queue ahead times a recent duration."""
        durations = sorted(self._durations)
        typical = durations[len(durations) // 2] if durations else 5.0
        return max(1, math.ceil(typical * max(1, self.in_hand) / HEAVY_WORKERS))

    def status(self) -> dict:
        return {"in_hand": self.in_hand, "limit": self.limit, "refused": self.refused}


def _log_failure(future: Future) -> None:
    if not future.cancelled() and future.exception() is not None:
        log.error("a control failed", exc_info=future.exception())


def json_answer(content) -> Response:
    """``content`` as a ready JSON response (the server's own form: :func:`plain`, NaN →
    null), rendered on the calling thread."""
    body = json.dumps(plain(content), ensure_ascii=False, allow_nan=False,
                      separators=(",", ":")).encode("utf-8")
    return Response(body, media_type="application/json")


class HeavyGateMiddleware:
    """ASGI middleware: a heavy request past the gate's bound gets 429 (503 when closing)."""

    def __init__(self, app, gate_of):
        self.app = app
        self.gate_of = gate_of  # → the Admission (the services start with the lifespan)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["path"] not in HEAVY_PATHS \
                or scope["method"] != "POST":  # fmt: skip
            return await self.app(scope, receive, send)
        gate = self.gate_of()
        if not gate.enter():
            return await self._refuse(send, gate)
        t0 = time.monotonic()
        try:
            return await self.app(scope, receive, send)
        finally:
            gate.leave(time.monotonic() - t0)

    async def _refuse(self, send, gate: Admission) -> None:
        if gate.closing:
            status, code, detail = 503, "unavailable", "the server is shutting down"
        else:
            status, code = 429, "overloaded"
            detail = f"{gate.in_hand} plans or detections are already in hand (the limit)"
        body = json.dumps({"error": code, "detail": detail, "hint": RETRY_HINT}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"),
                                (b"retry-after", str(gate.retry_after()).encode()),
                                (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
