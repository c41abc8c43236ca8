"""Security by default: who may call the API, from which page, with which body (issue 15).

One ASGI middleware, :class:`Guard`, in front of every route:

- **Token off loopback.** With a token configured (always when listening off loopback), every
  ``/api/`` route needs it, the event stream and the photos included: header
  ``Authorization: Bearer TOKEN`` or ``X-Poolbot-Token``, ``?token=TOKEN``, or the cookie the
  server sets on the first request that carried it (``HttpOnly``, ``SameSite=Strict``: what lets
  ``<img src>`` and ``EventSource`` carry it). The pages (``/``, ``/camera``, ``/web/*``) hold no
  data and stay open: they are what asks for the token.
- **No web page can drive the robot.** Every state-changing request (any method but GET, HEAD,
  OPTIONS), on every interface, loopback too: when a browser sent it (``Origin`` or
  ``Sec-Fetch-Site``), its ``Host`` must be a name of this server (an IP literal, ``localhost``,
  this machine's host name, the ``--host`` given, or ``POOLBOT_ALLOWED_HOSTS``: no DNS
  rebinding), its ``Origin`` must be that same host, and ``Sec-Fetch-Site`` must not be
  ``cross-site``/``same-site``. The dashboard's own requests are same-origin and pass; curl and
  scripts send neither header and need only the token.
- **Bodies that cannot hurt the parser.** A JSON body nested deeper than ``JSON_DEPTH`` or with a
  number longer than ``NUMBER_DIGITS`` characters is refused with 400 before any route parses it
  (Python's parser would fail with RecursionError or ValueError: a 500).
- **Paths never shown.** :func:`scrub` takes file-system paths out of any text an error shows.

Refusals leave in the server's error format (``{"error", "detail", "hint"}``).
"""

from __future__ import annotations

import json
import os
import re
import secrets
import socket
from http.cookies import SimpleCookie
from ipaddress import ip_address
from urllib.parse import parse_qs, urlsplit

TOKEN_HEADER = "x-poolbot-token"
COOKIE = "poolbot_token"
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}
OPEN_PREFIXES = ("/web/",)
OPEN_PATHS = {"/", "/camera", "/favicon.ico"}
JSON_DEPTH = 32  # nesting a table state needs: 3
NUMBER_DIGITS = 64  # characters of one JSON number (a coordinate needs ~20)
JSON_SCAN_LIMIT = 200_000  # bytes of a JSON body the guard scans (the plan route caps at 100 kB)
TOKEN_HINT = ("enter the token printed by 'poolbot serve' (the dashboard and camera page ask for "
              "it once), or send the header 'Authorization: Bearer TOKEN'")
ORIGIN_HINT = ("open the dashboard from this server's own address (the one 'poolbot serve' "
               "printed); other web pages may not drive the robot. A name of your own for this "
               "machine goes in POOLBOT_ALLOWED_HOSTS (comma-separated)")
_PATH = re.compile(r"(?:[A-Za-z]:)?(?:[\\/][^\s\\/'\":]+){2,}[\\/]?")


def scrub(text: str) -> str:
    """``text`` with every absolute file-system path replaced by its last part."""
    return _PATH.sub(lambda m: "…/" + re.split(r"[\\/]", m.group(0).rstrip("/\\"))[-1], text)


def allowed_hosts(bind_host: str) -> set[str]:
    """Host names (beside IP literals) this server answers to as a browser's target."""
    names = {"localhost", bind_host.lower()}
    try:
        name = socket.gethostname().lower()
        names |= {name, f"{name}.local", name.split(".")[0]}
    except OSError:
        pass
    extra = os.environ.get("POOLBOT_ALLOWED_HOSTS", "")
    names |= {h.strip().lower() for h in extra.split(",") if h.strip()}
    return names


def host_name(hostport: str) -> str:
    """``example.com:8000`` / ``[::1]:8000`` → ``example.com`` / ``::1``."""
    hostport = hostport.strip().lower()
    if hostport.startswith("["):
        return hostport[1:].split("]", 1)[0]
    if hostport.count(":") == 1:
        return hostport.split(":", 1)[0]
    return hostport


def _is_ip(name: str) -> bool:
    try:
        ip_address(name)
        return True
    except ValueError:
        return False


class Guard:
    """The ASGI middleware (see the module docstring). ``token_of()`` → the token or None."""

    def __init__(self, app, token_of, hosts_of):
        self.app = app
        self.token_of = token_of  # callables: the settings arrive with the lifespan
        self.hosts_of = hosts_of

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope.get("headers", [])}
        method, path = scope["method"], scope["path"]

        refusal = self._check_browser(method, headers)
        if refusal:
            return await _refuse(send, 403, "forbidden_origin", refusal, ORIGIN_HINT)

        set_cookie = None
        token = self.token_of()
        if token is not None and path.startswith("/api/"):
            given, from_cookie = given_token(scope, headers)
            if not given:
                return await _refuse(send, 401, "unauthorized", "this route needs the access "
                                     "token", TOKEN_HINT)
            if not secrets.compare_digest(given.encode(), token.encode()):
                return await _refuse(send, 401, "unauthorized", "wrong access token", TOKEN_HINT)
            if not from_cookie:
                set_cookie = f"{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict"

        if method not in SAFE_METHODS and headers.get("content-type", "").startswith(
                "application/json"):
            body, more = await _read_all(receive, JSON_SCAN_LIMIT)
            problem = None if more else json_problem(body)
            if problem:
                return await _refuse(send, 400, "invalid_json", problem,
                                     "send a plain JSON object, e.g. "
                                     '{"balls": [[x, y] or null × 16], "group": "open"}')
            receive = _replay(body, more, receive)

        if set_cookie is None:
            return await self.app(scope, receive, send)

        async def send_with_cookie(message):
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []),
                                                  (b"set-cookie", set_cookie.encode())]}
            await send(message)

        return await self.app(scope, receive, send_with_cookie)

    def _check_browser(self, method: str, headers: dict) -> str | None:
        """Why a browser's request is refused, or None."""
        origin, fetch_site = headers.get("origin"), headers.get("sec-fetch-site")
        if origin is None and fetch_site is None:
            return None  # not a browser: only the token counts
        host = host_name(headers.get("host", ""))
        if not (_is_ip(host) or host in self.hosts_of()):
            return f"this server does not answer to the host name {host[:80]!r}"
        if method in SAFE_METHODS:
            return None
        if fetch_site in ("cross-site", "same-site"):
            return "a request from another web site may not change the robot's state"
        if origin is not None:
            if origin == "null":
                return "a request from an opaque origin may not change the robot's state"
            o = urlsplit(origin)
            if host_name(o.netloc) != host or o.netloc.lower() != headers.get("host", "").lower():
                return (f"a request from {origin[:80]} may not change the robot's state "
                        "(only this server's own pages may)")
        return None


def given_token(scope, headers) -> tuple[str, bool]:
    given = headers.get(TOKEN_HEADER, "")
    auth = headers.get("authorization", "")
    if not given and auth.lower().startswith("bearer "):
        given = auth[7:].strip()
    if not given:
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        given = (query.get("token") or [""])[0]
    if given:
        return given, False
    cookie = SimpleCookie()
    try:
        cookie.load(headers.get("cookie", ""))
    except Exception:  # a malformed cookie header is no token
        return "", False
    morsel = cookie.get(COOKIE)
    return (morsel.value, True) if morsel else ("", False)


def json_problem(raw: bytes) -> str | None:
    """Why ``raw`` is refused before parsing (too deep, a huge number, not JSON), or None."""
    depth = digits = 0
    in_string = escaped = False
    for byte in raw:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:
                in_string = False
            continue
        if byte == 0x22:
            in_string, digits = True, 0
        elif byte in b"[{":
            depth += 1
            if depth > JSON_DEPTH:
                return f"the JSON body is nested more than {JSON_DEPTH} deep"
        elif byte in b"]}":
            depth -= 1
        if byte in b"0123456789+-.eE":
            digits += 1
            if digits > NUMBER_DIGITS:
                return f"the JSON body has a number longer than {NUMBER_DIGITS} characters"
        else:
            digits = 0
    return None


async def _read_all(receive, limit: int) -> tuple[bytes, bool]:
    """The body up to ``limit`` bytes; ``more`` if it goes on (the route's own limit refuses)."""
    chunks, size = [], 0
    while True:
        message = await receive()
        if message["type"] != "http.request":
            return b"".join(chunks), False
        chunk = message.get("body", b"")
        chunks.append(chunk)
        size += len(chunk)
        if not message.get("more_body", False):
            return b"".join(chunks), False
        if size > limit:
            return b"".join(chunks), True


def _replay(body: bytes, more: bool, receive):
    sent = False

    async def replay():
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": more}
        return await receive()

    return replay


async def _refuse(send, status: int, code: str, detail: str, hint: str) -> None:
    body = json.dumps({"error": code, "detail": detail, "hint": hint}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})
