"""The live event stream: every pipeline, link and robot event, fanned out to browsers.

Producers are threads (the µC bridge, the pipeline worker, the virtual robot); consumers are
``async`` server-sent-event responses, one per open browser. :class:`EventHub` bridges the two:
``publish`` may be called from any thread and hands the event to each subscriber's own asyncio
loop with ``call_soon_threadsafe``. Each event is a JSON object with a ``type`` and a
monotonically increasing ``id``; the hub also logs every event to the run folder (see
``app.server.storage``) so that a session's history survives the server.

``publish`` never raises to its caller (the µC bridge, the pipeline, the robot's threads): an
event that cannot be logged or converted is reported in the server log and the caller goes on.

Decision (DESIGN.md leaves the transport open): server-sent events, not WebSocket — they need no
extra dependency, reconnect on their own in the browser, and every message flows server → browser
(browsers talk back through the plain HTTP routes).
"""

from __future__ import annotations

import asyncio
import itertools
import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.server.jsonable import plain
from physics.errors import BadInput

log = logging.getLogger("poolbot.events")

HISTORY = 200  # events kept for a browser that connects late
QUEUE_LIMIT = 1000  # events a slow browser may lag behind before it is dropped
SUBSCRIBER_LIMIT = 32  # open event streams at once (a reconnect flood is refused past it)


class Event(dict):
    """One event; ``frame`` its server-sent-event text, made once on the publishing thread (a
    plan's event is large: formatting it per open browser on the server's loop held up the
    controls)."""

    __slots__ = ("frame",)


@dataclass
class Subscriber:
    """One open event stream: its loop, its queue and the role it declared."""

    loop: asyncio.AbstractEventLoop
    queue: asyncio.Queue
    role: str = "dashboard"  # "dashboard" or "camera"
    since: float = field(default_factory=time.time)


class EventHub:
    """Thread-safe publish; asyncio subscribe. ``log`` (optional) receives every event."""

    def __init__(self, log: Callable[[dict], None] | None = None):
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self._subscribers: list[Subscriber] = []
        self._history: deque[dict] = deque(maxlen=HISTORY)
        self._log = log
        self._listeners: list[Callable[[dict], None]] = []
        self.published = 0  # events so far

    def publish(self, type_: str, **data: Any) -> dict:
        """Send one event to every subscriber; returns the event. Never raises."""
        try:
            body = plain(data)
        except Exception:  # a producer's thread must survive any event
            log.exception("event %s could not be converted", type_)
            body = {"detail": "this event could not be converted (see the server log)"}
        with self._lock:
            event = Event({"type": type_, "id": next(self._ids), "time": time.time(), **body})
            self._history.append(event)
            self.published += 1
            subscribers = list(self._subscribers)
            listeners = list(self._listeners)
        if self._log is not None:
            try:
                self._log(event)
            except Exception:  # a full disk must not stop the robot
                log.exception("event %s could not be logged", type_)
        if subscribers:
            try:
                event.frame = sse_format(event)
            except Exception:  # not JSON after all: each stream reports it as it sends
                log.exception("event %s could not be formatted", type_)
        for sub in subscribers:
            try:
                sub.loop.call_soon_threadsafe(_offer, sub.queue, event)
            except RuntimeError:  # that browser's loop has closed
                self.unsubscribe(sub)
        for listener in listeners:
            try:
                listener(event)
            except Exception:  # a broken listener must not break the publishing thread
                log.exception("event listener failed on %s", type_)
        return event

    def listen(self, callback: Callable[[dict], None]) -> None:
        """Call ``callback(event)`` on the publishing thread for every event (tests, bench)."""
        with self._lock:
            self._listeners.append(callback)

    def unlisten(self, callback: Callable[[dict], None]) -> None:
        with self._lock:
            if callback in self._listeners:
                self._listeners.remove(callback)

    def subscribe(self, role: str = "dashboard") -> Subscriber:
        """A new subscriber on the running loop (call from async code); :class:`BadInput`
        (``too_many_streams``, 503) past ``SUBSCRIBER_LIMIT`` open streams."""
        sub = Subscriber(asyncio.get_running_loop(), asyncio.Queue(QUEUE_LIMIT), role)
        with self._lock:
            if len(self._subscribers) >= SUBSCRIBER_LIMIT:
                raise BadInput(f"{len(self._subscribers)} event streams are open already",
                               hint="close other dashboard tabs, then reload",
                               code="too_many_streams")
            self._subscribers.append(sub)
        return sub

    def unsubscribe(self, sub: Subscriber) -> None:
        with self._lock:
            if sub in self._subscribers:
                self._subscribers.remove(sub)

    def close(self) -> None:
        """End every open stream (the server is stopping)."""
        with self._lock:
            subscribers, self._subscribers = list(self._subscribers), []
        for sub in subscribers:
            try:
                sub.loop.call_soon_threadsafe(_offer, sub.queue, None)
            except RuntimeError:
                pass

    def count(self, role: str) -> int:
        """How many subscribers declared ``role`` (e.g. open camera pages)."""
        with self._lock:
            return sum(1 for s in self._subscribers if s.role == role)

    def history(self, type_: str | None = None) -> list[dict]:
        with self._lock:
            return [e for e in self._history if type_ is None or e["type"] == type_]


def _offer(queue: asyncio.Queue, event: dict | None) -> None:
    if queue.full():
        queue.get_nowait()  # drop the oldest: a stalled browser resynchronises from status
    queue.put_nowait(event)


def sse_format(event: dict) -> str:
    """One server-sent-event frame (``id`` + ``data``); an :class:`Event`'s is made once."""
    frame = getattr(event, "frame", None)
    if frame is not None:
        return frame
    return f"id: {event['id']}\ndata: {json.dumps(event, separators=(',', ':'))}\n\n"
