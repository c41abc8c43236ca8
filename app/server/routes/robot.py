"""``POST /api/robot/{move,cancel,shot,rack}``: the virtual robot's buttons.

``move``, ``cancel`` and ``shot`` press the machine's buttons (the firmware handles them exactly
as real presses); ``rack`` is the virtual table's "new rack" control: it breaks a fresh rack.
With a real board (``--serial``) there is no virtual robot: 409, press the machine's buttons.
The routes are ``async`` and press at once on the server's event loop (a press is a flag the
firmware reads: it never blocks), so they never wait behind a plan or a thread pool (issue 15);
*cancel* also tells the pipeline at once that the request in hand must not be sent.
"""

from __future__ import annotations

from fastapi import APIRouter

from app.server.deps import Authorized, ServicesDep
from app.server.schemas import RobotPressed, responses
from physics.errors import BadInput

BUTTONS = ("move", "cancel", "shot", "rack")

router = APIRouter(prefix="/api/robot", tags=["robot"])


def _press(services, button: str) -> dict:
    robot = services.robot
    if robot is None:
        raise BadInput("there is no virtual robot: the server drives a real board",
                       hint="press the button on the machine itself", code="no_robot")
    robot.press(button)
    return {"pressed": button, "robot": robot.status()}


@router.post("/move", dependencies=[Authorized], response_model=None,
             responses=responses(RobotPressed, "pressed", 401, 409))
async def move(services: ServicesDep) -> dict:
    """Press *move*: the machine goes to the other park position."""
    return _press(services, "move")


@router.post("/cancel", dependencies=[Authorized], response_model=None,
             responses=responses(RobotPressed, "pressed", 401, 409))
async def cancel(services: ServicesDep) -> dict:
    """Press *cancel*: the machine stops; a shot arriving now is receipted and ignored."""
    services.pipeline.cancel("cancel was pressed on the dashboard")
    return _press(services, "cancel")


@router.post("/shot", dependencies=[Authorized], response_model=None,
             responses=responses(RobotPressed, "pressed", 401, 409))
async def shot(services: ServicesDep) -> dict:
    """Press *take a shot*: the µC sends its shot request and the pipeline starts."""
    return _press(services, "shot")


@router.post("/rack", dependencies=[Authorized], response_model=None,
             responses=responses(RobotPressed, "pressed", 401, 409))
async def new_rack(services: ServicesDep) -> dict:
    """Break a fresh rack on the virtual table (one at a time, and one more queued at most)."""
    return _press(services, "rack")
