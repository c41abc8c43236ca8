"""The settings, and the one place the PC controller (``app/``) reads the process environment.

What it reads from outside the command line, and where that lands:
- ``POOLBOT_<SECTION>_<KEY>`` (and the ``--params`` file) are ``physics.params.Params``'s
  (``Params.from_args`` / ``Params.load``), and ``POOLBOT_JAX_CACHE`` (the persistent compile
  cache, shared by the server and the command line) is ``physics.jaxconfig``'s;
- ``POOLBOT_TOKEN`` and ``POOLBOT_DATA``: :func:`make_settings`, the server's access token and data
  folder when ``--token`` / ``--data`` are not given; ``POOLBOT_RETENTION_GB``,
  ``POOLBOT_RETENTION_DAYS`` (what the data folder keeps, ``app.server.storage.Retention``) and
  ``POOLBOT_PLAN_QUEUE`` (plans and photos in hand before 429, ``app.server.admission``);
  ``POOLBOT_ALLOWED_HOSTS`` is read by ``app.server.security`` (extra host names of the server).
(The simulator's ``POOLBOT_SIM_DEVICES`` and the vision benchmark's ``POOLBOT_FRAMES`` belong to
those packages.)

The server's settings are read once at start (``poolbot serve`` options), validated, frozen.
Decisions left open by DESIGN.md:
- Default data folder ``./poolbot-data`` (``--data`` or ``POOLBOT_DATA``): beside where the
  server was started, so a user finds the photos without looking for a hidden folder.
- Listening on any address that is not loopback requires an access token. It is generated
  (``secrets.token_urlsafe``) unless given (``--token`` / ``POOLBOT_TOKEN``) and printed at
  start. On loopback no token is needed. Clients send it as ``Authorization: Bearer TOKEN``,
  ``X-Poolbot-Token: TOKEN`` or ``?token=TOKEN``; the pages keep it in the browser's storage.
- The camera source: ``virtual`` (the virtual robot's synthetic camera) or ``phone`` (capture
  requests go to open camera pages). Default: ``virtual`` with the virtual robot, ``phone`` with
  ``--serial``.
"""

from __future__ import annotations

import ipaddress
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path

from app.server.admission import DEFAULT_LIMIT as DEFAULT_PLAN_QUEUE
from app.server.storage import Retention
from physics.errors import BadInput
from physics.params import Params

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000
CAMERAS = ("virtual", "phone")


@dataclass(frozen=True)
class Settings:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT
    serial: str | None = None  # pyserial URL of a real board; None = the virtual robot
    data_dir: Path = Path("poolbot-data")
    token: str | None = None  # access token; required (generated) off loopback
    camera: str = "virtual"
    params: Params = field(default_factory=Params)
    warm_planner: bool = True  # compile and run the planner once at start
    seed: int | None = None  # the virtual robot's random seed (racks, execution noise)
    robot_time_scale: float = 1.0  # the virtual machine runs this many times faster than life
    retention: Retention = field(default_factory=Retention)  # what the data folder keeps
    plan_queue: int = DEFAULT_PLAN_QUEUE  # plans/photos in hand (running + waiting) before 429

    @property
    def virtual(self) -> bool:
        return self.serial is None

    @property
    def upload_limit(self) -> int:
        return self.params.serial.upload_limit


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def make_settings(
    host: str = DEFAULT_HOST,
    port: int = DEFAULT_PORT,
    serial: str | None = None,
    data_dir: str | os.PathLike | None = None,
    token: str | None = None,
    camera: str | None = None,
    params: Params | None = None,
    warm_planner: bool = True,
    seed: int | None = None,
    robot_time_scale: float = 1.0,
    retention: Retention | None = None,
    plan_queue: int | None = None,
) -> Settings:
    """Validated settings; a token is generated when listening off loopback without one."""
    if not 0 <= port <= 65535:
        raise BadInput(f"port {port} is not a TCP port", hint="give --port between 1 and 65535")
    if not (robot_time_scale > 0 and robot_time_scale < float("inf")):
        raise BadInput(f"time scale {robot_time_scale} is not a positive number",
                       hint="1 runs the virtual machine in real time")
    camera = camera or ("virtual" if serial is None else "phone")
    if camera not in CAMERAS:
        raise BadInput(f"unknown camera {camera!r}", hint="use --camera virtual or --camera phone")
    if camera == "virtual" and serial is not None:
        raise BadInput(
            "the virtual camera films the virtual robot's table, not a real board's",
            hint="with --serial use the phone camera page (--camera phone, the default)",
        )
    token = token or os.environ.get("POOLBOT_TOKEN") or None
    if token is None and not is_loopback(host):
        token = secrets.token_urlsafe(12)
    data = Path(data_dir or os.environ.get("POOLBOT_DATA") or "poolbot-data")
    try:
        data.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(
            f"cannot create the data folder {data}: {exc.strerror}",
            hint="give a writable folder with --data DIR",
        ) from None
    if retention is None:
        defaults = Retention()
        retention = Retention(
            max_bytes=int(_env_number("POOLBOT_RETENTION_GB", defaults.max_bytes / 1e9) * 1e9),
            max_age_days=_env_number("POOLBOT_RETENTION_DAYS", defaults.max_age_days),
        )
    if plan_queue is None:
        plan_queue = int(_env_number("POOLBOT_PLAN_QUEUE", DEFAULT_PLAN_QUEUE))
    if plan_queue < 1:
        raise BadInput(f"a plan queue of {plan_queue} admits nothing",
                       hint="POOLBOT_PLAN_QUEUE is at least 1 (default 16)")
    return Settings(
        host=host,
        port=port,
        serial=serial,
        data_dir=data,
        token=token,
        camera=camera,
        params=params or Params(),
        warm_planner=warm_planner,
        seed=seed,
        robot_time_scale=robot_time_scale,
        retention=retention,
        plan_queue=plan_queue,
    )


def _env_number(name: str, default: float) -> float:
    raw = os.environ.get(name)
    if not raw:
        return default
    try:
        value = float(raw)
    except ValueError:
        value = -1.0
    if not (value > 0 and value < float("inf")):
        raise BadInput(f"{name}={raw!r} is not a positive number",
                       hint=f"unset it for the default ({default:g})")
    return value
