"""The HTTP API's request and response models (pydantic), for ``/docs`` and the tests.

The routes read their bodies themselves (a photo is streamed and refused past the upload limit
before it is all in memory), so these models *document* the bodies: each route names its
request body (:func:`request_body`) and its responses (:func:`responses`) from here, and the
tests validate real answers against them. Every model allows extra keys, so that a field
added to an answer reaches clients before it is described here.

Units and frames (the README's "Contracts"): metres, seconds, radians; the table frame has its
origin at pocket 0, ``x`` along the length, ``y`` along the width; pockets are numbered 0-5
counter-clockwise from the origin; ball 0 is the cue ball, 1-7 solids, 8 the eight, 9-15 stripes.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Group = Literal["open", "solids", "stripes"]
XY = tuple[float, float]
BALLS_DOC = "16 entries, ball n at index n: [x, y] in metres (table frame), null when off the table"


class Model(BaseModel):
    model_config = ConfigDict(extra="allow")


class ErrorOut(Model):
    """Every error: what happened and what to do."""

    error: str = Field(description="short machine-readable code, e.g. invalid_table_state")
    detail: str = Field(description="what was wrong")
    hint: str = Field(description="what to do about it")


class PlanRequest(Model):
    """A table state to plan for (``POST /api/plan`` with ``Content-Type: application/json``)."""

    balls: list[XY | None] = Field(description=BALLS_DOC, min_length=16, max_length=16)
    group: Group = Field("open", description="the robot's ball group")


class Shot(Model):
    x: float = Field(description="striker tip before the stroke, m (table frame)")
    y: float = Field(description="striker tip before the stroke, m (table frame)")
    angle: float = Field(description="direction the cue ball is sent, rad in [0, 2π), CCW from +x")
    power: int = Field(description="1 soft, 2 medium, 3 hard", ge=1, le=3)


class Predicted(Model):
    """What the simulation of the shot as aimed says."""

    first_contact: int | None = Field(description="ball the cue ball touches first; null: none")
    pocketed: list[tuple[int, int]] = Field(description="[ball, pocket 0-5] of each ball potted")
    scratch: bool = Field(description="the cue ball is pocketed")


class Paths(Model):
    dt: float = Field(description="s between samples")
    balls: dict[str, list[XY]] = Field(description="ball id → its centres, m, every dt")


class Alternative(Model):
    """A runner-up shot, judged like the chosen one."""

    shot: Shot
    score: float = Field(description="expected score (see Plan.score)")
    success_probability: float = Field(description="share of noisy samples that pot own balls")
    intent: str = Field("pot", description='"pot" or "safety" (a position shot in practice)')
    position_value: float = Field(0.0, description="mean next-pot chance where the visit goes on")
    opponent_value: float = Field(0.0, description="mean opponent's chance where it ends")
    predicted: Predicted


class Sweep(Model):
    """Score over angle for each power (the dashboard's chart). Either ``angles`` (degrees, one
    per score) or ``angle_step_deg`` (score i at i × step)."""

    scores: list[list[float | None]] = Field(
        description="one list per power 1-3; null where the robot cannot take the shot")
    angles: list[float] | None = Field(None, description="degrees of each score")
    angle_step_deg: float | None = Field(None, description="degrees between scores")


class Plan(Model):
    """The planner's answer: the shot to take, and why."""

    shot: Shot | None = Field(description="null when no shot is worth taking (see message, hint)")
    score: float | None = Field(
        description="expected score over noisy samples: +1 per own ball potted, -1 a foul, "
        "-1.5 more for a scratch, ±10 for winning or losing on the eight, plus 2 × the next-pot "
        "chance the shot leaves (planner.weight_* in poolbot.toml)")
    success_probability: float | None = Field(
        description="share of noisy samples that pot an own ball; 0 for a position shot/safety")
    intent: str = Field("pot", description='"pot", or "safety" (a position shot in practice)')
    predicted: Predicted | None = None
    paths: Paths | None = Field(None, description="predicted paths of every ball that moves")
    alternatives: list[Alternative] = Field(default_factory=list)
    balls: list[XY | None] = Field(description="the table state it was planned from; " + BALLS_DOC)
    group: str = Field(description="the robot's group when planned")
    message: str = Field("", description="why, in words (pockets numbered 0-5)")
    hint: str | None = None
    timings: dict[str, float] = Field(default_factory=dict, description="seconds per stage")
    counts: dict[str, int] = Field(default_factory=dict, description="shots simulated per stage")
    sweep: Sweep | None = None


class Detection(Model):
    """The vision stage's answer (``POST /api/detect``)."""

    balls: list[XY | None] = Field(description=BALLS_DOC)
    confidence: list[float | None] = Field(description="per ball, 0-1 (identity of its number)")
    warnings: list[str] = Field(description="what looks doubtful, in words")
    photo: str | None = Field(None, description="URL of the photo with the detections drawn")


class FrameAccepted(Model):
    accepted: bool
    used_for: Literal["capture", "plan", "stored"] = Field(
        description="capture: it answered a shot request's capture; plan: detected and planned "
        "for the dashboard; stored: a request is in hand, the photo is only kept on disk")
    bytes: int


class RobotPressed(Model):
    pressed: Literal["move", "cancel", "shot", "rack"]
    robot: dict[str, Any] = Field(description="the virtual robot's state after the press")


class Link(Model):
    connected: bool


class Table(Model):
    length: float = Field(description="m, along x")
    width: float = Field(description="m, along y")
    ball_radius: float = Field(description="m")


class Status(Model):
    """Everything the dashboard shows, in one snapshot."""

    links: dict[str, Link] = Field(description='"mcu" (the board or virtual robot), "camera"')
    game: dict[str, Any] = Field(description="the game: group, shots, racks, last outcome")
    last_plan: Plan | None = None
    last_plan_run: str | None = Field(None, description="run of the last plan, e.g. 0003-mcu")
    last_detection: dict[str, Any] | None = None
    photo: str | None = Field(None, description="URL of the last photo with its detections")
    timeline: dict[str, Any] | None = Field(None, description="stages of the last shot request")
    errors: list[ErrorOut] = Field(description="recent errors, oldest first, with stage and time")
    planner: dict[str, Any] = Field(description="state: cold, warming, ready or failed")
    busy: bool = Field(description="a shot request is in hand")
    virtual: bool = Field(description="the virtual robot runs (no --serial)")
    robot: dict[str, Any] | None = None
    auth: bool = Field(description="routes that upload or move need the access token")
    run: str = Field(description="this server run's name (its folder under the data folder)")
    storage: dict[str, Any] | None = Field(None, description="the data disk's state: ok, full, "
                                           "read_only or failed, with what is not being kept")
    admission: dict[str, Any] | None = Field(None, description="heavy requests in hand and bound")
    scoring: dict[str, Any] | None = Field(None, description="the planner's score weights")
    table: Table = Field(description="the table geometry the dashboard draws (physics.geometry)")


class Game(Model):
    """The game against a person (``physics.match.Match``): whose turn, groups, ball in hand."""

    turn: str | None = Field(None, description="robot or opponent")
    over: bool | None = Field(None, description="the game has ended")
    result: str | None = Field(None, description="won or lost (the robot's), once over")
    place: list[float] | None = Field(None, description="[x, y] m: where to put the cue ball")
    called_pocket: int | None = Field(None, description="pocket 0-5 called for the eight")
    version: int | None = Field(None, description="counts the game's changes: keep the highest")
    mode: str | None = Field(None, description="game (a game against a person was started: "
                             "safeties) or practice (the robot plays alone)")


class GameHistory(Model):
    """Every turn of this game: photo, table state, plan, what was inferred, outcome."""

    turns: list[dict[str, Any]] = Field(default_factory=list)


class Event(Model):
    """One server-sent event (``data:`` line of ``GET /api/events``)."""

    type: str = Field(description="hello, timeline, plan, photo, error, planner, link, robot, "
                      "table, request")
    id: int = Field(description="increasing")
    time: float | None = Field(None, description="Unix time, s")


def responses(model: type[BaseModel] | None, description: str, *errors: int) -> dict:
    """The ``responses=`` of a route: its answer's model, and the error model at ``errors``."""
    out: dict = {200: {"description": description, "model": model}} if model else {}
    for status in errors:
        out[status] = {"model": ErrorOut, "description": ERROR_WHEN.get(status, "error")}
    return out


ERROR_WHEN = {
    400: "bad upload (e.g. a multipart form without a 'file' field)",
    401: "the access token is missing or wrong (off loopback)",
    404: "no such photo in this run",
    409: "no virtual robot (a real board is driven), or busy",
    413: "the upload is larger than serial.upload_limit",
    415: "the body is not a JPEG/PNG image",
    422: "invalid request: a bad table state or parameter, or a photo vision could not read",
}

IMAGE_CONTENT = {
    "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
    "image/png": {"schema": {"type": "string", "format": "binary"}},
    "multipart/form-data": {"schema": {"type": "object", "required": ["file"], "properties": {
        "file": {"type": "string", "format": "binary", "description": "the photo"}}}},
}


def request_body(description: str, json_model: type[BaseModel] | None = None,
                 image: bool = True) -> dict:
    """The ``openapi_extra=`` of a route that reads its body itself."""
    content: dict = dict(IMAGE_CONTENT) if image else {}
    if json_model is not None:
        content["application/json"] = {"schema": json_model.model_json_schema()}
    return {"requestBody": {"required": True, "description": description, "content": content}}
