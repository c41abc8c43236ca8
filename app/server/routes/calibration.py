"""``/api/calibration``: the shot records, the fit and the fitted file in use (issue 12).

- ``GET /api/calibration``: shots recorded, left out (and why), the current values, the last
  fit's values ± uncertainty and residuals (``app.server.calibration``).
- ``POST /api/calibration/fit``: *calibrate now*: the fit starts in the background and the
  answer comes at once; the robot keeps playing; a ``calibration`` event says when it is done.
- ``POST /api/calibration/reload``: apply a fitted file now, without a restart: the body
  ``{"file": "RUN/FILE.toml"}`` (a file in a run folder of the data folder), or no body for this
  run's ``fitted.toml``.
"""

from __future__ import annotations

import json
from typing import Any, Literal

from fastapi import APIRouter, Request
from pydantic import Field

from app.server.deps import Authorized, ServicesDep, read_body
from app.server.schemas import Model, responses
from physics.errors import BadInput

BODY_LIMIT = 4096  # bytes of a reload request

router = APIRouter(prefix="/api/calibration", tags=["calibration"])


class CalibrationOut(Model):
    """The calibration panel's figures."""

    records: int = Field(description="shot records appended in this run")
    records_file: str = Field(description="RUN/shots.jsonl they are appended to")
    left_out: int = Field(description="shots whose after state cannot be their outcome")
    left_out_recent: list[str] = Field(description="why, for the recent ones")
    fit_state: Literal["idle", "running", "done", "failed"]
    fit_error: str | None
    fit_seconds: float | None
    fit: dict[str, Any] | None = Field(description="the last fit: constants, powers, noise "
                                       "(value, sigma, start), residuals before and after")
    applied: str | None = Field(description="RUN/FILE.toml in use, null: the start parameters")
    current: dict[str, Any] = Field(description="the planner's fitted keys now")


def _calibration(services):
    return services.pipeline.calibration


@router.get("", response_model=None, responses=responses(CalibrationOut, "the panel's figures"))
def status(services: ServicesDep) -> dict:
    """Shots recorded, left out, the current values and the last fit."""
    return _calibration(services).status()


@router.post("/fit", dependencies=[Authorized], response_model=None,
             responses=responses(CalibrationOut, "the fit started", 401, 409))
def calibrate_now(services: ServicesDep) -> dict:
    """*Calibrate now*: fit every shot record of the data folder in the background."""
    return _calibration(services).calibrate_now()


@router.post("/reload", dependencies=[Authorized], response_model=None,
             responses=responses(CalibrationOut, "the file applied", 400, 401, 404, 422))
async def reload(request: Request, services: ServicesDep) -> dict:
    """Apply a fitted parameters file now: ``{"file": "RUN/FILE.toml"}`` or this run's
    ``fitted.toml``."""
    body = await read_body(request, BODY_LIMIT)
    name = None
    if body.strip():
        try:
            obj = json.loads(body)
        except (json.JSONDecodeError, UnicodeDecodeError):
            obj = None
        if not isinstance(obj, dict) or not isinstance(obj.get("file", ""), str):
            raise BadInput("the body must be {\"file\": \"RUN/FILE.toml\"} or empty",
                           hint="leave it empty for this run's fitted.toml", code="bad_name")
        name = obj.get("file") or None
    return _calibration(services).reload(name)
