"""The FastAPI application: routers, error format, lifespan of the services.

``create_app(settings)`` starts the services (µC link, camera hub, pipeline, planner warm-up) in
the lifespan and closes them after; ``create_app(services=...)`` serves services a caller already
started (tests, the pipeline benchmark). Every error leaves as ``{"error", "detail", "hint"}``:
:class:`BadInput` with the status its code names, request-validation errors as 422, unknown routes
as 404, and anything unexpected as 500 with the same shape (and its traceback in the log; the
detail never shows a file-system path).

In front of the routes (issue 15): :class:`app.server.security.Guard` (the token off loopback on
every ``/api/`` route, Origin and Host of every state-changing request, JSON bodies that cannot
hurt the parser) and :class:`app.server.admission.HeavyGateMiddleware` (plans and photos in hand
bounded, 429 + ``Retry-After`` past the bound).
"""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.server.admission import HeavyGateMiddleware
from app.server.jsonable import plain_response_class
from app.server.routes import (
    calibration,
    camera,
    events,
    game,
    pages,
    plan,
    robot,
    status,
    table,
)
from app.server.security import Guard, allowed_hosts, scrub
from app.server.services import Services
from app.server.settings import Settings
from app.version import version
from physics.errors import BadInput

log = logging.getLogger("poolbot.server")

API_DESCRIPTION = (
    "Control server of an autonomous 8-ball pool robot. Units: metres, seconds, radians. Table "
    "frame: origin at pocket 0, x along the length, y along the width; pockets 0-5 "
    "counter-clockwise from the origin (0, 1 the middle of the y = 0 side, 2, 3, 4 the middle of "
    "the far side, 5). Balls: 0 cue, 1-7 solids, 8 the eight, 9-15 stripes. Every error is "
    '{"error", "detail", "hint"}. Off loopback, routes that upload or move the robot need the '
    "access token printed by poolbot serve (header 'Authorization: Bearer TOKEN')."
)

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
    "english_pool_set": 422,
    "bad_calibration": 422,
    "busy": 409,
    "no_robot": 409,
    "not_found": 404,
    "bad_name": 400,
    "too_many_streams": 503,
    "unavailable": 503,
    "not_robot_turn": 409,
    "game_over": 409,
    "nothing_to_confirm": 409,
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
        description=API_DESCRIPTION,
        version=version(),
        lifespan=lifespan,
        docs_url=None,  # /docs is poolbot's own offline page (routes/pages.py)
        redoc_url=None,
        default_response_class=plain_response_class(),  # NaN → null, numpy → numbers
    )
    for module in (pages, camera, plan, status, events, robot, game, table, calibration):
        app.include_router(module.router)
    pages.mount_static(app)

    hosts: set[str] = set()

    def hosts_of() -> set[str]:
        if not hosts:
            hosts.update(allowed_hosts(app.state.services.settings.host))
        return hosts

    app.add_middleware(HeavyGateMiddleware, gate_of=lambda: app.state.services.admission)
    app.add_middleware(Guard, token_of=lambda: app.state.services.settings.token,
                       hosts_of=hosts_of)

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
        detail = scrub(f"{type(exc).__name__}: {exc}")
        return JSONResponse({"error": "internal", "detail": detail,
                             "hint": "a bug in poolbot: the traceback is in the server log"},
                            status_code=500)

    return app
