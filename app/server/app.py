"""The FastAPI application: routers, error format, lifespan of the services.

``create_app(settings)`` starts the services (µC link, camera hub, pipeline, planner warm-up) in
the lifespan and closes them after; ``create_app(services=...)`` serves services a caller already
started (tests, the pipeline benchmark). Every error leaves as ``{"error", "detail", "hint"}``:
:class:`BadInput` with the status its code names, request-validation errors as 422, unknown routes
as 404, and anything unexpected as 500 with the same shape (and its traceback in the log).
"""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.server.routes import camera, events, game, pages, plan, robot, status
from app.server.services import Services
from app.server.settings import Settings
from physics.errors import BadInput

log = logging.getLogger("poolbot.server")

STATUS_OF_CODE = {
    "unauthorized": 401,
    "too_large": 413,
    "bad_image": 415,
    "no_image": 400,
    "invalid_table_state": 422,
    "no_balls": 422,
    "too_many_balls": 422,
    "unidentifiable_ball": 422,
    "no_table": 422,
    "bad_calibration": 422,
    "busy": 409,
    "no_robot": 409,
    "not_found": 404,
    "not_robot_turn": 409,
    "game_over": 409,
}


def create_app(settings: Settings | None = None, services: Services | None = None) -> FastAPI:
    if (settings is None) == (services is None):
        raise ValueError("give settings (the app starts its services) or running services")

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        own = services is None
        app.state.services = Services.start(settings) if own else services
        try:
            yield
        finally:
            if own:
                app.state.services.close()

    app = FastAPI(
        title="poolbot",
        description="Control server of an autonomous 8-ball pool robot (DESIGN.md HTTP API).",
        lifespan=lifespan,
    )
    for module in (pages, camera, plan, status, events, robot, game):
        app.include_router(module.router)
    pages.mount_static(app)

    @app.exception_handler(BadInput)
    async def bad_input(request: Request, exc: BadInput):
        return JSONResponse(exc.to_json(), status_code=STATUS_OF_CODE.get(exc.code, 400))

    @app.exception_handler(RequestValidationError)
    async def invalid_request(request: Request, exc: RequestValidationError):
        first = exc.errors()[0] if exc.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()))
        return JSONResponse(
            {"error": "invalid_request", "detail": f"{where}: {first.get('msg', 'invalid')}",
             "hint": "see /docs for this route's request format"},
            status_code=422,
        )

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException):
        hint = "see /docs for the routes" if exc.status_code in (404, 405) else ""
        return JSONResponse({"error": f"http_{exc.status_code}", "detail": str(exc.detail),
                             "hint": hint}, status_code=exc.status_code)

    @app.exception_handler(Exception)
    async def unexpected(request: Request, exc: Exception):
        log.exception("unexpected error on %s", request.url.path)
        return JSONResponse({"error": "internal", "detail": f"{type(exc).__name__}: {exc}",
                             "hint": "a bug in poolbot: the traceback is in the server log"},
                            status_code=500)

    return app
