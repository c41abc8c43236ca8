"""``POST /api/detect`` (photo → table state) and ``POST /api/plan`` (photo or table state →
plan). Both keep what they receive and produce in the run folder, like the µC pipeline."""

from __future__ import annotations

import json

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool

from app.deps import Authorized, ServicesDep, read_body, read_image_upload
from physics import rules, table_state
from physics.errors import BadInput

JSON_LIMIT = 100_000  # bytes: a table state is well under 1 kB

router = APIRouter(prefix="/api", tags=["plan"])


@router.post("/detect", dependencies=[Authorized])
async def detect(request: Request, services: ServicesDep) -> dict:
    """Body: a JPEG/PNG photo (raw or multipart ``file``). Returns ``{"balls": [[x, y] or null
    × 16], "confidence": [...], "warnings": [...], "photo": url of the annotated photo}``."""
    data = await read_image_upload(request, services.settings.upload_limit)
    pipeline = services.pipeline
    item = services.store.next_item("api")
    _, found = await run_in_threadpool(pipeline.detect_photo, data, item)
    return {**found, "photo": f"/api/photo/{pipeline.last_photo}"}


@router.post("/plan", dependencies=[Authorized])
async def plan(request: Request, services: ServicesDep) -> dict:
    """Body: a photo (as for ``/api/detect``), or JSON ``{"balls": [[x, y] or null × 16],
    "group": "open" | "solids" | "stripes"}``. Returns the plan object (DESIGN.md)."""
    pipeline = services.pipeline
    item = services.store.next_item("api")
    if request.headers.get("content-type", "").startswith("application/json"):
        body = _json(await read_body(request, JSON_LIMIT))
        groups = rules.get(services.params.planner.game).GROUPS
        group = body.get("group", groups[0])
        if group not in groups:
            raise BadInput(f"unknown group {group!r}", hint=f"group is one of {', '.join(groups)}")
        balls = table_state.from_json(body.get("balls"), services.params)
        services.store.save_state(item, balls)
        return await run_in_threadpool(pipeline.plan_state, balls, item, group)
    data = await read_image_upload(request, services.settings.upload_limit)
    balls, _ = await run_in_threadpool(pipeline.detect_photo, data, item)
    return await run_in_threadpool(pipeline.plan_state, balls, item)


def _json(raw: bytes) -> dict:
    try:
        body = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BadInput(f"the body is not valid JSON: {exc}",
                       hint='send {"balls": [[x, y] or null × 16], "group": "open"}') from None
    if not isinstance(body, dict):
        raise BadInput("the JSON body must be an object",
                       hint='send {"balls": [[x, y] or null × 16], "group": "open"}')
    return body
