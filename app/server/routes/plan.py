"""``POST /api/detect`` (photo → table state) and ``POST /api/plan`` (photo or table state →
plan). Both keep what they receive and produce in the run folder, like the µC pipeline. The plan
is rendered to JSON on the heavy thread that made it, never on the event loop (issue 15)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from app import table_input
from app.server.deps import Authorized, ServicesDep, read_body, read_image_upload
from app.server.schemas import Detection, PlanRequest, request_body, responses
from app.server.schemas import Plan as PlanOut
from physics import rules
from physics.errors import BadInput

PLAN_HINT = 'send {"balls": [[x, y] or null × 16], "group": "open"}'
JSON_LIMIT = 100_000  # bytes: a table state is well under 1 kB

router = APIRouter(prefix="/api", tags=["plan"])


@router.post(
    "/detect", dependencies=[Authorized], response_model=None,
    summary="photo → table state",
    openapi_extra=request_body("the photo: raw JPEG/PNG body, or multipart field 'file'"),
    responses=responses(Detection, "the balls found, with confidences and warnings",
                        400, 401, 413, 415, 422),
)
async def detect(request: Request, services: ServicesDep) -> dict:
    """Body: a JPEG/PNG photo (raw or multipart ``file``). Returns ``{"balls": [[x, y] or null
    × 16], "confidence": [...], "warnings": [...], "photo": url of the annotated photo}``."""
    data = await read_image_upload(request, services.settings.upload_limit)
    pipeline = services.pipeline
    item = services.store.next_item("api")
    _, found = await services.admission.heavy(pipeline.detect_photo, data, item)
    photo = pipeline.last_photo
    return {**found, "photo": f"/api/photo/{photo}" if photo else None}


@router.post(
    "/plan", dependencies=[Authorized], response_model=None,
    summary="photo or table state → the shot to take",
    openapi_extra=request_body("a photo (as for /api/detect), or a table state as JSON",
                               PlanRequest),
    responses=responses(PlanOut, "the plan (shot null when none is worth taking)",
                        400, 401, 413, 415, 422),
)
async def plan(request: Request, services: ServicesDep) -> Response:
    """Body: a photo (as for ``/api/detect``), or JSON ``{"balls": [[x, y] or null × 16],
    "group": "open" | "solids" | "stripes"}``. Returns the plan: the shot, its score and
    success, the predicted outcome and paths, the runners-up and the message saying why."""
    pipeline = services.pipeline
    item = services.store.next_item("api")
    if request.headers.get("content-type", "").startswith("application/json"):
        body = _json(await read_body(request, JSON_LIMIT))
        groups = rules.get(services.params.planner.game).GROUPS
        group = body.get("group", groups[0])
        if group not in groups:
            raise BadInput(f"unknown group {group!r}", hint=f"group is one of {', '.join(groups)}")
        balls = table_input.balls_from_json(body, services.params)
        services.store.save_state(item, balls)
        return await services.admission.heavy_answer(pipeline.plan_state, balls, item, group)
    data = await read_image_upload(request, services.settings.upload_limit)
    balls, _ = await services.admission.heavy(pipeline.detect_photo, data, item)
    return await services.admission.heavy_answer(pipeline.plan_state, balls, item)


def _json(raw: bytes) -> dict:
    body = table_input.parse_json(raw, "the body", hint=PLAN_HINT, code="bad_input")
    if not isinstance(body, dict):
        raise BadInput("the JSON body must be an object", hint=PLAN_HINT)
    return body
