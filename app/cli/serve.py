"""``poolbot serve``: the server, the dashboard and the camera page.

With no ``--serial`` it runs the virtual robot (firmware on its simulated machine behind a
pseudo-terminal, synthetic camera, physics table). With ``--serial URL`` (a device such as
``/dev/ttyUSB0`` or ``/dev/rfcomm0``, or ``socket://host:port``) it talks to a real board and the
photos come from the phone camera page (``/camera``) or any client posting images.

Listens on 127.0.0.1 unless ``--host`` says otherwise; then an access token is generated (or
taken from ``--token`` / ``POOLBOT_TOKEN``) and printed, with the addresses to open on a phone.
With ``--https`` it speaks TLS with its own certificate (``app.cli.tls``: made on first use, kept
in the data folder, its fingerprint printed), or with ``--cert``/``--key``: a phone's browser gives
the camera page its live camera only over https.
"""

from __future__ import annotations

import errno
import socket
import sys

from app.cli import add_common, load_params
from app.server.settings import CAMERAS, DEFAULT_HOST, DEFAULT_PORT, is_loopback
from physics.errors import BadInput

PHONE_STEPS = (  # printed at start with --https
    "the browser warns that it does not know this certificate (it is this PC's own):",
    "check that it shows the fingerprint above (Chrome: tap 'Not secure', then the",
    "certificate; Safari: Show Details, view the certificate), then go on (Chrome:",
    "Advanced, Proceed; Safari: visit this website): the camera page films live.",
)


def register(sub) -> None:
    p = sub.add_parser("serve", help="the server and dashboard (virtual robot without --serial)")
    p.add_argument("--serial", metavar="URL",
                   help="pyserial URL of the board (/dev/ttyUSB0, socket://host:port); "
                   "without it the virtual robot runs")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to listen on (default {DEFAULT_HOST}; others need the token)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"default {DEFAULT_PORT}")
    p.add_argument("--data", metavar="DIR",
                   help="data folder: one sub-folder per run keeps every photo, table state "
                   "and plan (default ./poolbot-data)")
    p.add_argument("--token", help="access token to require (default: generated off loopback)")
    p.add_argument("--camera", choices=CAMERAS,
                   help="where photos come from (default: virtual with the virtual robot, "
                   "phone with --serial)")
    p.add_argument("--seed", type=int, help="random seed of the virtual robot")
    p.add_argument("--time-scale", type=float, default=1.0, metavar="K",
                   help="run the virtual machine K times faster than real time")
    p.add_argument("--no-warm", action="store_true", help="do not warm up the planner at start")
    p.add_argument("--https", action="store_true",
                   help="speak https (a phone's browser gives the camera page its live camera "
                   "only over https): a certificate is made on first use and kept in the data "
                   "folder")
    p.add_argument("--cert", metavar="PEM", help="with --https: your own certificate file")
    p.add_argument("--key", metavar="PEM", help="with --https: the private key of --cert")
    add_common(p)
    p.set_defaults(func=main)


def main(args) -> int:
    import uvicorn

    from app.server.app import create_app
    from app.server.settings import make_settings

    settings = make_settings(
        host=args.host, port=args.port, serial=args.serial, data_dir=args.data,
        token=args.token, camera=args.camera, params=load_params(args),
        warm_planner=not args.no_warm, seed=args.seed, robot_time_scale=args.time_scale,
    )
    check_tls_args(args)  # a mistyped command is told first, whatever else is wrong
    check_port_free(settings.host, settings.port)
    certificate = tls_certificate(args, settings)
    _announce(settings, certificate)
    if settings.warm_planner:
        from app.cli.progress import announce_compiles

        # No prefetch here: the warm-up thread loads its programs itself, after the imports
        # (a program deserialized while the server's threads start crashed the process).
        announce_compiles()  # the warm-up's first compile says so on stderr
    app = create_app(settings)
    ssl = {}
    if certificate:
        ssl = {"ssl_certfile": str(certificate.cert), "ssl_keyfile": str(certificate.key)}
        app.state.tls = {"fingerprint": certificate.fingerprint}  # shown on the dashboard
    uvicorn.run(app, host=settings.host, port=settings.port, log_level="warning",
                timeout_graceful_shutdown=2, **ssl)
    return 0


def check_tls_args(args) -> None:
    """:class:`BadInput` for ``--cert``/``--key`` without ``--https``, or one without the other."""
    if not args.https:
        if args.cert or args.key:
            raise BadInput("--cert and --key are for https",
                           hint="add --https: poolbot serve --https --cert CERT.pem --key KEY.pem")
        return
    if bool(args.cert) != bool(args.key):
        raise BadInput("--cert and --key go together",
                       hint="give both, or neither to let poolbot make its own certificate")


def tls_certificate(args, settings):
    """The certificate ``--https`` serves (``app.cli.tls.Certificate``), None without it."""
    from app.cli import tls

    if not args.https:  # (the options were checked first: check_tls_args)
        return None
    if args.cert:
        return tls.own_certificate(args.cert, args.key)
    return tls.server_certificate(settings.data_dir, _hosts(settings))


def check_port_free(host: str, port: int) -> None:
    """:class:`BadInput` when ``host:port`` cannot be listened on (another server has it),
    checked before anything starts, so that the user sees the reason instead of uvicorn's."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds
            s.bind((host, port))
    except OSError as exc:
        busy = exc.errno in (errno.EADDRINUSE, errno.EACCES)
        raise BadInput(
            f"cannot listen on {host}:{port}: "
            + ("the port is in use (another poolbot serve?)" if exc.errno == errno.EADDRINUSE
               else exc.strerror or str(exc)),
            hint=f"stop the other server, or pick another port: poolbot serve --port {port + 1}"
            if busy else "give --host 127.0.0.1, 0.0.0.0 or an address of this machine",
            code="port_busy" if busy else "bad_host",
        ) from None


def _hosts(settings) -> list[str]:
    """The addresses to open the server at."""
    if settings.host in ("0.0.0.0", "::"):
        return [_lan_address() or "localhost"]
    return [settings.host]


def _announce(settings, certificate=None) -> None:
    query = f"?token={settings.token}" if settings.token else ""
    scheme = "https" if certificate else "http"
    for host in _hosts(settings):
        base = f"{scheme}://{host}:{settings.port}"
        print(f"poolbot: dashboard    {base}/{query}")
        print(f"poolbot: camera page  {base}/camera{query}")
    if certificate:
        made = "made now, " if certificate.made else ""
        print(f"poolbot: certificate  {certificate.cert} ({made}SHA-256 fingerprint below)")
        print(f"poolbot:              {certificate.fingerprint}")
        for k, line in enumerate(PHONE_STEPS):
            print(f"poolbot: {'on the phone' if k == 0 else '':<12} {line}")
    elif not is_loopback(settings.host):
        print("poolbot: plain http: a phone's browser gives the camera page no live camera "
              "(photos can still be uploaded); add --https for it")
    if settings.token:
        print(f"poolbot: access token {settings.token}  (uploads and robot buttons need it)")
    link = settings.serial or "virtual robot (firmware on a simulated machine, pseudo-terminal)"
    print(f"poolbot: µC link      {link}")
    print(f"poolbot: camera       {settings.camera}")
    print(f"poolbot: data folder  {settings.data_dir.resolve()}")
    sys.stdout.flush()


def _lan_address() -> str | None:
    """This machine's address on its local network (no packet is sent)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("10.255.255.255", 1))
            return s.getsockname()[0]
    except OSError:
        return None
