"""``GET /`` the dashboard, ``GET /camera`` the phone camera page, ``GET /docs`` the API's
documentation, ``/web/*`` their modules.

``/favicon.ico`` is a small drawing of a ball (a browser asks for it on every page; without it
each page load logs a failed request).

``/docs`` is poolbot's own page (``web/docs.html``), drawn in the browser from ``/openapi.json``
with nothing loaded from elsewhere: FastAPI's default Swagger UI comes from a CDN and is a blank
page offline, where a robot on a local network often is."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles

import web

WEB_DIR = Path(web.__file__).resolve().parent
NO_CACHE = {"Cache-Control": "no-cache"}
FAVICON = (  # the eight ball
    '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 16 16">'
    '<circle cx="8" cy="8" r="7.5" fill="#111"/><circle cx="8" cy="8" r="3.6" fill="#fff"/>'
    '<text x="8" y="10.6" font-size="7" font-family="sans-serif" text-anchor="middle" '
    'fill="#111">8</text></svg>'
)

router = APIRouter(tags=["pages"])


@router.get("/", include_in_schema=False)
def dashboard() -> FileResponse:
    return FileResponse(WEB_DIR / "index.html", headers=NO_CACHE)


@router.get("/camera", include_in_schema=False)
def camera_page() -> FileResponse:
    return FileResponse(WEB_DIR / "camera.html", headers=NO_CACHE)


@router.get("/favicon.ico", include_in_schema=False)
def favicon() -> Response:
    return Response(FAVICON, media_type="image/svg+xml",
                    headers={"Cache-Control": "max-age=86400"})


@router.get("/docs", include_in_schema=False)
def api_docs() -> FileResponse:
    return FileResponse(WEB_DIR / "docs.html", headers=NO_CACHE)


def mount_static(app: FastAPI) -> None:
    app.mount("/web", StaticFiles(directory=WEB_DIR), name="web")
