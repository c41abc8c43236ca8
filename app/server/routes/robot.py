"""``POST /api/robot/{move,cancel,shot,rack,stop}``: the robot's buttons and its emergency stop.

``move``, ``cancel`` and ``shot`` press the virtual robot's buttons (the firmware handles them
exactly as real presses); ``rack`` is the virtual table's "new rack" control: it breaks a fresh
rack. With a real board (``--serial``) there is no virtual robot: 409, press the machine's
buttons.

``stop`` is the emergency stop, with a real board and the virtual robot alike: the request in
hand is cancelled (no shot is sent after the answer), and the protocol-v2 ``stop`` frame goes to
the board over the serial link at once (``app.robot.bridge.MicroBridge.stop``; resent until the
board receipts it). The firmware acts on it as on its own stop button: a motion ends before its
next step, the striker does not fire, a shot that arrives later is ignored, and the machine
cools down. A seed board (protocol v1 only) has no stop over the link; the answer says so.
With the virtual robot its stop button is pressed too when the link could not take the stop.

Every route here is ``async`` with ``async`` dependencies, so it is answered on the server's
event loop at once: never behind a plan, a thread pool or a lock that plans hold (issue 15;
``app.server.admission``). The port write of the stop is handed to the control executor and
not awaited, so a stalled port cannot block the loop.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from pydantic import Field

from app.server.deps import require_token
from app.server.schemas import Model, RobotPressed, responses
from app.server.services import Services
from physics.errors import BadInput

BUTTONS = ("move", "cancel", "shot", "rack")

router = APIRouter(prefix="/api/robot", tags=["robot"])


async def _services(request: Request) -> Services:
    return request.app.state.services


async def _authorized(request: Request) -> None:
    """The token check, on the event loop (a sync dependency would wait for a pool thread)."""
    require_token(request, request.app.state.services)


ControlServices = Annotated[Services, Depends(_services)]
ControlAuthorized = Depends(_authorized)


class RobotStopped(Model):
    stopped: bool = Field(description="always true: the request in hand is cancelled")
    cancelled: bool = Field(description="a shot request was in hand and will not be answered")
    link: dict[str, Any] = Field(
        description="the stop over the serial link: sent (the frame goes out now, bool), "
        "protocol, detail")
    robot: dict[str, Any] | None = Field(
        description="the virtual robot's state, or null with a real board")


def _press(services, button: str) -> dict:
    robot = services.robot
    if robot is None:
        raise BadInput("there is no virtual robot: the server drives a real board",
                       hint="press the button on the machine itself", code="no_robot")
    robot.press(button)
    return {"pressed": button, "robot": robot.status()}


@router.post("/move", dependencies=[ControlAuthorized], response_model=None,
             responses=responses(RobotPressed, "pressed", 401, 409))
async def move(services: ControlServices) -> dict:
    """Press *move*: the machine goes to the other park position."""
    return _press(services, "move")


@router.post("/cancel", dependencies=[ControlAuthorized], response_model=None,
             responses=responses(RobotPressed, "pressed", 401, 409))
async def cancel(services: ControlServices) -> dict:
    """Press *cancel*: the machine stops; a shot arriving now is receipted and ignored."""
    services.pipeline.cancel("cancel was pressed on the dashboard")
    return _press(services, "cancel")


@router.post("/shot", dependencies=[ControlAuthorized], response_model=None,
             responses=responses(RobotPressed, "pressed", 401, 409))
async def shot(services: ControlServices) -> dict:
    """Press *take a shot*: the µC sends its shot request and the pipeline starts."""
    return _press(services, "shot")


@router.post("/rack", dependencies=[ControlAuthorized], response_model=None,
             responses=responses(RobotPressed, "pressed", 401, 409))
async def new_rack(services: ControlServices) -> dict:
    """Break a fresh rack on the virtual table (one at a time, and one more queued at most)."""
    return _press(services, "rack")


@router.post("/stop", dependencies=[ControlAuthorized], response_model=None,
             summary="emergency stop, over the serial link",
             responses=responses(RobotStopped, "stopped", 401))
async def stop(services: ControlServices) -> dict:
    """The emergency stop: the request in hand is cancelled (no shot is sent after this
    answer) and the stop frame is written to the board over the serial link at once (protocol
    v2; resent until receipted: ``/api/status`` → ``links.mcu.stop`` says ``receipted``). The
    firmware ends any motion before its next step, never fires the striker, ignores a late shot
    and cools down. Works with a real board and the virtual robot; a seed board (v1) cannot be
    stopped over the link: ``link.sent`` is false and the detail says to press its stop
    button."""
    cancelled = services.pipeline.cancel("stop was pressed on the dashboard")
    link = _stop_over_link(services)
    robot = services.robot
    if robot is not None and not link["sent"]:
        robot.press("stop")  # the virtual machine's own stop button
        link = {**link, "detail": link["detail"] + "; the virtual stop button was pressed"}
    return {"stopped": True, "cancelled": cancelled, "link": link,
            "robot": robot.status() if robot is not None else None}


def _stop_over_link(services) -> dict:
    """Hand the stop to the control thread (a port write must not block the event loop, nor
    the answer wait for a thread); what the answer can say of it now."""
    bridge = services.bridge
    if bridge is None:
        return {"sent": False, "protocol": None, "detail": "there is no µC link"}
    if not bridge.link.v2:
        return bridge.stop()  # says why, writes nothing
    services.admission.control_soon(bridge.stop)
    if not bridge.connected:
        return {"sent": False, "protocol": 2, "detail": f"the link is down ({bridge.error}): "
                "the stop is resent while the board is reopened"}
    return {"sent": True, "protocol": 2, "detail": "the stop is being written to the board; "
            "/api/status → links.mcu.stop says when it is receipted"}
