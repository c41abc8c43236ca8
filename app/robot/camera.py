"""The camera hub: capture requests out, photos in (seed §9.3, over HTTP).

The PC asks for a photo; the camera answers with one. Two kinds of camera:
- a *virtual camera* (``source``): a function returning encoded image bytes — the virtual
  robot's synthetic camera rendering its simulated table;
- *camera pages*: phones showing ``/camera``, each holding the event stream open with
  ``role=camera``. A capture request is a ``capture`` event on that stream; the page grabs a frame
  and POSTs it to ``/api/camera/frame``.

Each request waits ``serial.photo_timeout`` for a photo and asks again, ``serial.attempts`` times
at most (:func:`app.robot.retry.until_answered`), then raises its
:class:`~app.robot.retry.LinkTimeout` so that the pipeline tells the user.
A frame that arrives while no request is waiting is *unsolicited*: the caller decides what to do
with it (the pipeline plans from it for the dashboard, without answering the µC).
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from app.robot.retry import NoAnswer, until_answered
from physics.params import Params

if TYPE_CHECKING:  # the hub's type only: the robot's parts do not import the server
    from app.server.events import EventHub


class CameraHub:
    def __init__(
        self,
        hub: EventHub,
        params: Params,
        source: Callable[[], bytes] | None = None,
    ):
        self.hub = hub
        self.params = params
        self.source = source
        self._cond = threading.Condition()
        self._ids = itertools.count(1)
        self._waiting: int | None = None  # id of the capture request waiting for a frame
        self._frame: bytes | None = None
        self.last_frame_time: float | None = None
        self.frames_received = 0

    @property
    def kind(self) -> str:
        return "virtual" if self.source is not None else "phone"

    def status(self) -> dict:
        pages = self.hub.count("camera")
        return {
            "kind": self.kind,
            "connected": self.source is not None or pages > 0,
            "pages": pages,
            "last_frame": self.last_frame_time,
            "frames": self.frames_received,
            "waiting": self._waiting is not None,
        }

    def request_frame(self) -> tuple[bytes, int]:
        """One photo and the number of attempts it took; :class:`LinkTimeout` after the last."""
        s = self.params.serial

        def attempt(n: int) -> bytes:
            request = next(self._ids)
            if self.source is not None:
                try:
                    return self.source()
                except Exception as exc:  # a broken renderer is a camera that did not answer
                    raise NoAnswer(str(exc)) from exc
            with self._cond:
                self._waiting, self._frame = request, None
            self.hub.publish("capture", request=request, attempt=n)
            with self._cond:
                got = self._cond.wait_for(lambda: self._frame is not None, s.photo_timeout)
                frame, self._frame, self._waiting = self._frame, None, None
            if not got or frame is None:
                raise NoAnswer(f"no photo within {s.photo_timeout:g} s")
            return frame

        return until_answered(
            self.hub, "camera", s.attempts, attempt,
            detail=f"the camera sent no photo after {s.attempts} capture requests "
            f"({s.photo_timeout:g} s each)",
            hint="open /camera on the phone (or check that its page is still open and on "
            "the same network), or POST a photo to /api/camera/frame",
        )

    def submit_frame(self, data: bytes) -> bool:
        """A photo from a camera; True if it answered a waiting capture request."""
        with self._cond:
            self.frames_received += 1
            self.last_frame_time = time.time()
            if self._waiting is None:
                return False
            self._frame = data
            self._cond.notify_all()
            return True
