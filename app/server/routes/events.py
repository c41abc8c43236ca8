"""``GET /api/events``: the live event stream (server-sent events).

The first event is ``hello`` with the whole status; then every event of the hub as it happens.
``?role=camera`` marks the stream as a camera page's: the camera link counts it, and capture
requests reach it. A comment line every ``KEEPALIVE`` seconds keeps proxies from closing it.
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from app.server.deps import ServicesDep
from app.server.events import sse_format
from app.server.schemas import Event, responses

KEEPALIVE = 15.0  # s
ROLES = ("dashboard", "camera")

router = APIRouter(prefix="/api", tags=["events"])


@router.get(
    "/events", response_model=None, response_class=StreamingResponse,
    summary="the live event stream (server-sent events)",
    responses={200: {"description": "text/event-stream; each data line is one Event",
                     "content": {"text/event-stream": {"schema": Event.model_json_schema()}}},
               422: responses(None, "", 422)[422]},
)
async def events(request: Request, services: ServicesDep, role: str = "dashboard"):
    """``hello`` with the whole status first, then every event as it happens. ``role=camera``
    marks a camera page (capture requests reach it)."""
    if role not in ROLES:
        role = "dashboard"
    hub = services.hub
    sub = hub.subscribe(role)
    if role == "camera":
        hub.publish("link", link="camera", state="up", detail="a camera page connected")

    async def stream():
        try:
            yield sse_format({"type": "hello", "id": 0, "role": role,
                              "status": services.status()})
            while True:
                try:
                    event = await asyncio.wait_for(sub.queue.get(), KEEPALIVE)
                except TimeoutError:
                    if await request.is_disconnected():
                        return
                    yield ": keepalive\n\n"
                    continue
                if event is None:
                    return
                yield sse_format(event)
        finally:
            hub.unsubscribe(sub)
            if role == "camera":
                hub.publish("link", link="camera", state="down" if not hub.count("camera")
                            else "up", detail="a camera page left")

    headers = {"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}
    return StreamingResponse(stream(), media_type="text/event-stream", headers=headers)
