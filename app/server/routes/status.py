"""``GET /api/status`` (links, game, last plan and more) and ``GET /api/photo/NAME`` (a photo
of this run, e.g. the last one with its detections drawn)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, Response

from app.server.admission import json_answer
from app.server.deps import ServicesDep
from app.server.schemas import Status, responses
from app.server.storage import NAME_LIMIT
from physics.errors import BadInput

PHOTO_SUFFIXES = (".jpg", ".png")

router = APIRouter(prefix="/api", tags=["status"])


@router.get("/status", response_model=None,
            responses=responses(Status, "the snapshot the dashboard shows"))
def status(services: ServicesDep, request: Request) -> Response:
    """``{"links": {"mcu", "camera"}, "game", "last_plan", ...}``: what the dashboard shows;
    over https also ``tls``, the server certificate's SHA-256 ``fingerprint`` (that a phone's
    browser asks the user to accept). Rendered on this route's pool thread: the last plan is a
    few hundred kB of JSON, which must not hold up the event loop that answers the controls."""
    out = services.status()
    tls = getattr(request.app.state, "tls", None)  # set by ``poolbot serve --https``
    if tls:
        out = {**out, "tls": tls}
    return json_answer(out)


@router.get("/photo/{name}", response_model=None, response_class=FileResponse, responses={
    **responses(None, "", 404, 422),
    200: {"description": "the photo", "content": {"image/jpeg": {}, "image/png": {}}}})
def photo(name: str, services: ServicesDep) -> FileResponse:
    """A photo of this run by file name, e.g. the ``photo`` URL of ``/api/status``."""
    if len(name) > NAME_LIMIT:
        raise BadInput(f"a photo name of {len(name)} characters is not one of this run's",
                       hint="use the url of a photo event", code="bad_name")
    path = services.store.path(name)
    if path is None or path.suffix not in PHOTO_SUFFIXES:
        raise BadInput(f"no photo {name[:60]!r} in this run", hint="use the url of a photo event",
                       code="not_found")
    return FileResponse(path)
