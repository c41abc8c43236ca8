"""``poolbot firmware --port URL``: the µC program on a simulated machine, over a serial port.

Reads button presses from standard input, one a line (``move``, ``cancel``, ``shot``, ``stop``,
``quit``; end of input quits too) and prints each machine event as one JSON object a line:
``{"event": kind, "t": machine seconds, ...}`` (kinds in ``firmware.controller``). Numbers that
are not finite (a NaN shot frame) print as ``null``.

``--port`` takes any pyserial URL (a device, ``socket://host:port``, a pseudo-terminal path), or
``pty``: then the command makes a pair of joined pseudo-terminals, runs the firmware on one and
prints ``{"event": "port", "path": ...}`` with the other for the PC side to open.
"""

from __future__ import annotations

import json
import math
import sys
import threading

from app.cli import add_common, load_params
from physics.errors import BadInput
from physics.jsonable import plain

BUTTONS = ("move", "cancel", "shot", "stop")


def register(sub) -> None:
    p = sub.add_parser("firmware", help="run the µC program on a simulated machine")
    p.add_argument(
        "--port", required=True, metavar="URL", help="pyserial URL, device path, or 'pty'"
    )
    p.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="K",
        help="run the machine K times faster than real time (default 1)",
    )
    add_common(p)
    p.set_defaults(func=main)


class _Printer:
    def __init__(self, out):
        self.out = out
        self.lock = threading.Lock()

    def __call__(self, kind: str, data: dict) -> None:
        line = json.dumps({"event": kind, **plain(data)})
        with self.lock:
            self.out.write(line + "\n")
            self.out.flush()


def main(args) -> int:
    from firmware.host import HostRobot, PtyLink, config_from_params

    if not (args.time_scale > 0 and math.isfinite(args.time_scale)):
        raise BadInput(
            f"--time-scale must be a positive number, not {args.time_scale}",
            hint="1 is real time",
        )
    params = load_params(args)
    try:
        config = config_from_params(params)
    except ValueError as exc:
        raise BadInput(
            f"machine parameters rejected by the firmware: {exc}", hint="fix poolbot.toml"
        ) from None
    emit = _Printer(sys.stdout)
    link = None
    url = args.port
    if url == "pty":
        link = PtyLink()
        url = link.paths[0]
        emit("port", {"path": link.paths[1]})
    robot = HostRobot(
        url, config, emit, time_scale=args.time_scale, baudrate=params.serial.baudrate
    )
    try:
        robot.start()
    except Exception as exc:  # pyserial raises SerialException / OSError / ValueError
        if link is not None:
            link.close()
        raise BadInput(
            f"cannot open serial port {args.port}: {exc}",
            hint="give a device (/dev/ttyUSB0), socket://host:port, a pty path, or 'pty'",
            code="bad_port",
        ) from None
    try:
        for line in sys.stdin:
            word = line.strip().lower()
            if not word:
                continue
            if word == "quit":
                break
            if word not in BUTTONS:
                emit(
                    "error",
                    {
                        "code": "bad_button",
                        "detail": f"unknown button {word!r}",
                        "hint": "one of: move, cancel, shot, stop, quit",
                    },
                )
                continue
            if not robot.running:
                break
            robot.press(word)
    except KeyboardInterrupt:
        pass
    finally:
        robot.stop()
        if link is not None:
            link.close()
    return 1 if robot.failure else 0
