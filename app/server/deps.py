"""Reusable route dependencies: the running services, the access token, bounded uploads.

- :data:`ServicesDep` — the :class:`app.server.services.Services` of this app
  (``app.state.services``; tests build the app around their own).
- :data:`Authorized` — the access-token check of every route that uploads or moves the robot.
  Without a configured token (listening on loopback) everything is allowed.
- :func:`read_image_upload` — the photo of a request, raw body (``image/jpeg``, ``image/png``,
  ``application/octet-stream``) or multipart field ``file``, read in chunks and refused past the
  upload limit before it is all in memory.
"""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, Request
from starlette.requests import Request as StarletteRequest

from app.server.security import given_token
from app.server.services import Services
from physics.errors import BadInput

MULTIPART = "multipart/form-data"


def get_services(request: Request) -> Services:
    return request.app.state.services


ServicesDep = Annotated[Services, Depends(get_services)]


def require_token(request: Request, services: ServicesDep) -> None:
    """The token check (``app.server.security.Guard`` also applies it to every ``/api/`` route,
    reads included)."""
    expected = services.settings.token
    if expected is None:
        return
    given, _ = given_token(request.scope, {k.lower(): v for k, v in request.headers.items()})
    if not given or not secrets.compare_digest(given.encode(), expected.encode()):
        raise BadInput(
            "this route needs the access token" if not given else "wrong access token",
            hint="enter the token printed by 'poolbot serve' (the dashboard and camera page ask "
            "for it once), or send the header 'Authorization: Bearer TOKEN'",
            code="unauthorized",
        )


Authorized = Depends(require_token)


async def read_body(request: Request, limit: int) -> bytes:
    """The request body, refused with 413 as soon as it passes ``limit`` bytes."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise _too_large(int(declared), limit)
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise _too_large(size, limit)
        chunks.append(chunk)
    return b"".join(chunks)


async def read_image_upload(request: Request, limit: int) -> bytes:
    """The uploaded photo's bytes (raw body or multipart ``file``)."""
    body = await read_body(request, limit)
    ctype = request.headers.get("content-type", "")
    if not ctype.startswith(MULTIPART):
        return body

    async def replay():
        return {"type": "http.request", "body": body, "more_body": False}

    form = await StarletteRequest(request.scope, replay).form(max_files=1, max_fields=10)
    upload = form.get("file")
    if upload is None or isinstance(upload, str):
        raise BadInput(
            "the multipart upload has no file field 'file'",
            hint="send the photo as the form field 'file' (curl -F file=@photo.jpg)",
            code="no_image",
        )
    return await upload.read()


def _too_large(size: int, limit: int) -> BadInput:
    return BadInput(
        f"the upload is {size / 1e6:.1f} MB, more than the limit of {limit / 1e6:.1f} MB",
        hint="send a smaller photo (JPEG), or raise serial.upload_limit in poolbot.toml",
        code="too_large",
    )
