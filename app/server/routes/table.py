"""The dashboard's correction view: ``POST /api/table/correct`` (a misread table state fixed and
planned again), ``POST /api/table/confirm`` (the waiting shot may be sent) and
``GET``/``POST /api/table/confirmation`` (the confirm-before-shot setting). The rules are
:mod:`app.server.confirmation`'s."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import Field

from app.server.deps import Authorized, ServicesDep
from app.server.schemas import BALLS_DOC, XY, Model, responses
from physics import table_state
from physics.errors import BadInput

router = APIRouter(prefix="/api/table", tags=["table"])


class Correction(Model):
    """A corrected table state for the photo of ``run``."""

    run: str = Field(description="the run of the photo corrected, e.g. 0004-mcu")
    balls: list[XY | None] = Field(description=BALLS_DOC, min_length=16, max_length=16)


class Corrected(Model):
    run: str
    balls: list[XY | None] = Field(description=BALLS_DOC)
    planned: str = Field(description="now (the plan is here) or by_the_shot (the waiting shot "
                         "is planned again, then waits for confirmation again)")
    plan: dict | None = Field(None, description="the new plan, when planned now")
    stored: bool = Field(description="the correction was saved with the run")


class ConfirmRequest(Model):
    run: str | None = Field(None, description="the run whose shot is confirmed (any if absent)")


class Confirmed(Model):
    confirmed: bool
    run: str = Field(description="the run whose shot is sent")


class ConfirmationSetting(Model):
    confirm_before_shot: bool = Field(description="a shot request's plan waits for the person's "
                                      "confirmation on the dashboard before it is sent")


class ConfirmationStatus(Model):
    confirm_before_shot: bool
    wait_s: float = Field(description="how long a shot waits for confirmation, s")
    pending: dict | None = Field(None, description="the shot waiting now: run, since, left_s")


@router.post("/correct", dependencies=[Authorized], response_model=Corrected,
             summary="a corrected table state: saved with its run and planned again",
             responses=responses(None, "", 401, 404, 422))
async def correct(body: Correction, services: ServicesDep) -> dict:
    """The whole table state as the person says it is (balls moved, renumbered, removed); the
    camera's state of that run is saved beside it."""
    pipeline = services.pipeline
    detected = _detected(services, body.run)

    def replan(balls):
        return pipeline.plan_state(balls, body.run)

    out = await services.admission.heavy(services.confirmation.correct, body.run, body.balls,
                                         detected, replan)
    shown = pipeline.last_detection
    if shown is not None and shown.get("run") == body.run:
        shown["corrected"] = out["balls"]  # a dashboard loaded later shows the corrected state
    return out


@router.post("/confirm", dependencies=[Authorized], response_model=Confirmed,
             summary="send the shot that waits", responses=responses(None, "", 401, 409, 422))
async def confirm(services: ServicesDep, body: ConfirmRequest | None = None) -> dict:
    return services.confirmation.confirm(body.run if body else None)


@router.get("/confirmation", response_model=ConfirmationStatus,
            summary="the confirm-before-shot setting, and the shot waiting")
async def confirmation(services: ServicesDep) -> dict:
    return services.confirmation.status()


@router.post("/confirmation", dependencies=[Authorized], response_model=ConfirmationStatus,
             summary="switch confirm-before-shot (for this server run)",
             responses=responses(None, "", 401, 422))
async def set_confirmation(body: ConfirmationSetting, services: ServicesDep) -> dict:
    return services.confirmation.set_enabled(body.confirm_before_shot)


def _detected(services, run: str):
    """The table state the camera gave for ``run`` (its state file), or None."""
    path = services.store.path(f"{run}-state.txt")
    if path is None:
        if services.store.path(f"{run}-detection.json") is None:
            raise BadInput(f"no photo of run {run!r} in this session",
                           hint="correct the photo shown on the dashboard (its run is in the "
                           "photo's caption)", code="not_found")
        return None
    try:
        return table_state.read(path, services.params)
    except BadInput:
        return None
