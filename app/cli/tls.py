"""The certificate of ``poolbot serve --https``: browsers give a page the live camera only on
https (or localhost), so a phone on the local network needs the server to speak TLS.

The server makes its own certificate on first use (self-signed, an EC P-256 key, valid
``VALID_DAYS``) and keeps it in the data folder, ``<data>/tls/``, so that a phone that accepted it
once keeps trusting the same one. It is made anew when it expires within a week or does not name
an address the server is now reached at. It is made with the ``openssl`` command (the
``cryptography`` package is not among poolbot's dependencies); a user can instead give their own
certificate (``--cert``/``--key``, e.g. one made by mkcert, which the phone can be made to
trust).

The SHA-256 fingerprint is printed at start and shown on the dashboard: the phone's browser
warns about a certificate it does not know, and the user compares the fingerprint it shows
before accepting.
"""

from __future__ import annotations

import base64
import hashlib
import ipaddress
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from physics.errors import BadInput

FOLDER = "tls"  # under the data folder
CERT = "poolbot-cert.pem"
KEY = "poolbot-key.pem"
VALID_DAYS = 825  # the longest validity iOS accepts for a TLS certificate
RENEW_BEFORE_S = 7 * 24 * 3600  # made anew when it would expire within a week
SUBJECT = "/O=poolbot/CN=poolbot robot server"


@dataclass(frozen=True)
class Certificate:
    cert: Path
    key: Path
    fingerprint: str  # SHA-256 of the certificate, "AB:CD:…"
    made: bool  # made by this start (a phone must accept it anew)


def fingerprint(cert_pem: Path) -> str:
    """SHA-256 fingerprint of the first certificate of a PEM file, as browsers show it."""
    text = cert_pem.read_text("ascii", errors="replace")
    found = re.search(r"-----BEGIN CERTIFICATE-----(.+?)-----END CERTIFICATE-----", text, re.S)
    if not found:
        raise BadInput(f"{cert_pem}: no PEM certificate in it",
                       hint="give the certificate file (BEGIN CERTIFICATE), not the key")
    digest = hashlib.sha256(base64.b64decode("".join(found.group(1).split()))).hexdigest()
    return ":".join(digest[i : i + 2] for i in range(0, len(digest), 2)).upper()


def names_for(hosts: list[str]) -> list[str]:
    """The subject alternative names a certificate for ``hosts`` carries (loopback always)."""
    out = []
    for host in [*hosts, "localhost", "127.0.0.1"]:
        if host in ("0.0.0.0", "::", ""):
            continue
        try:
            name = f"IP:{ipaddress.ip_address(host)}"
        except ValueError:
            name = f"DNS:{host}"
        if name not in out:
            out.append(name)
    return out


def own_certificate(cert: str, key: str) -> Certificate:
    """The user's certificate and key files (``--cert``, ``--key``), checked to exist."""
    paths = Path(cert).expanduser(), Path(key).expanduser()
    for path in paths:
        if not path.is_file():
            raise BadInput(f"no such file: {path}",
                           hint="give --cert CERT.pem --key KEY.pem, or --https alone to let "
                           "poolbot make a certificate")  # fmt: skip
    return Certificate(paths[0], paths[1], fingerprint(paths[0]), made=False)


def server_certificate(data_dir: Path, hosts: list[str]) -> Certificate:
    """The server's own certificate in ``<data_dir>/tls/``, made when missing, expiring or not
    naming every one of ``hosts``."""
    folder = Path(data_dir) / FOLDER
    cert, key = folder / CERT, folder / KEY
    names = names_for(hosts)
    if cert.is_file() and key.is_file() and _still_good(cert, names):
        return Certificate(cert, key, fingerprint(cert), made=False)
    _make(folder, cert, key, names)
    return Certificate(cert, key, fingerprint(cert), made=True)


def _openssl() -> str:
    found = shutil.which("openssl")
    if found is None:
        raise BadInput(
            "--https needs a certificate, and the openssl command that makes one is not installed",
            hint="install openssl (apt install openssl, brew install openssl), or give your own "
            "certificate: poolbot serve --https --cert CERT.pem --key KEY.pem",
            code="no_openssl",
        )
    return found


def _still_good(cert: Path, names: list[str]) -> bool:
    """Whether ``cert`` is valid for another week and names every one of ``names``."""
    try:
        run = subprocess.run(
            [_openssl(), "x509", "-in", str(cert), "-noout", "-checkend", str(RENEW_BEFORE_S),
             "-ext", "subjectAltName"],
            capture_output=True, text=True, timeout=30,
        )  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return False
    if run.returncode != 0:  # expiring, or not a certificate
        return False
    have = {n.strip().replace("IP Address:", "IP:") for n in re.split(r"[,\n]", run.stdout)}
    return all(n in have for n in names)


def _make(folder: Path, cert: Path, key: Path, names: list[str]) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"cannot create {folder} for the certificate: {exc.strerror}",
                       hint="give a writable data folder with --data DIR") from None
    tmp_key, tmp_cert = folder / f".{KEY}.{os.getpid()}", folder / f".{CERT}.{os.getpid()}"
    command = [
        _openssl(), "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
        "-nodes", "-sha256", "-days", str(VALID_DAYS), "-subj", SUBJECT,
        "-addext", f"subjectAltName={','.join(names)}",
        "-addext", "extendedKeyUsage=serverAuth",
        "-keyout", str(tmp_key), "-out", str(tmp_cert),
    ]  # fmt: skip
    try:
        run = subprocess.run(command, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BadInput(f"openssl did not make the certificate: {exc}",
                       hint="give your own: --cert CERT.pem --key KEY.pem") from None
    if run.returncode != 0:
        tmp_key.unlink(missing_ok=True)
        tmp_cert.unlink(missing_ok=True)
        last = (run.stderr.strip().splitlines() or ["no message"])[-1]
        raise BadInput(f"openssl could not make the certificate: {last}",
                       hint="give your own: --cert CERT.pem --key KEY.pem",
                       code="certificate_failed")  # fmt: skip
    os.chmod(tmp_key, 0o600)  # the private key: this user's only
    os.replace(tmp_key, key)
    os.replace(tmp_cert, cert)
