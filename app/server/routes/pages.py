"""``GET /`` the dashboard, ``GET /camera`` the phone camera page, ``GET /docs`` the API's
documentation, ``/web/*`` their modules.

``/docs`` is poolbot's own page (``web/docs.html``), drawn in the browser from ``/openapi.json``
with nothing loaded from elsewhere: FastAPI's default Swagger UI comes from a CDN and is a blank
page offline, where a robot on a local network often is."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

import web

WEB_DIR = Path(web.__file__).resolve().parent
NO_CACHE = {"Cache-Control": "no-cache"}

router = APIRouter(tags=["pages"])


@router.get("/", include_in_schema=False)
def dashboard() -> FileResponse:
    return FileResponse(WEB_DIR / "index.html", headers=NO_CACHE)


@router.get("/camera", include_in_schema=False)
def camera_page() -> FileResponse:
    return FileResponse(WEB_DIR / "camera.html", headers=NO_CACHE)


@router.get("/docs", include_in_schema=False)
def api_docs() -> FileResponse:
    return FileResponse(WEB_DIR / "docs.html", headers=NO_CACHE)


def mount_static(app: FastAPI) -> None:
    app.mount("/web", StaticFiles(directory=WEB_DIR), name="web")
