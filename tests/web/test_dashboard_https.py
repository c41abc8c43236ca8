"""The dashboard and the camera page served over https (``poolbot serve --https``), in headless
Chromium told to accept the server's own certificate as a phone's user does: the dashboard shows
the certificate's fingerprint, and the camera page is a secure page (a browser gives it the
camera). Screenshots go to ``out/screenshots/``."""

from __future__ import annotations

import socket
import threading
import time

import pytest

PAGE_WAIT_MS = 15_000
SERVER_START = 20.0  # s


@pytest.fixture
def https_server(services_factory, web_params, tmp_path):
    """``(base_url, certificate)``: the app served by uvicorn over TLS with the certificate
    ``poolbot serve --https`` makes."""
    import uvicorn

    from app.cli import tls
    from app.server.app import create_app

    certificate = tls.server_certificate(tmp_path / "data", ["127.0.0.1"])
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    services = services_factory(port=port, params=web_params, seed=3)
    app = create_app(services=services)
    app.state.tls = {"fingerprint": certificate.fingerprint}  # as poolbot serve sets it
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                            timeout_graceful_shutdown=1, ssl_certfile=str(certificate.cert),
                            ssl_keyfile=str(certificate.key))  # fmt: skip
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name="uvicorn-https", daemon=True)
    thread.start()
    deadline = time.monotonic() + SERVER_START
    while not server.started:
        assert time.monotonic() < deadline, "the server did not start"
        time.sleep(0.05)
    yield f"https://127.0.0.1:{port}", certificate
    services.hub.close()
    server.should_exit = True
    thread.join(timeout=10)


def test_over_https_the_dashboard_shows_the_fingerprint_and_the_camera_page_is_secure(
        https_server, browser_factory, screenshot):
    base, certificate = https_server
    browser = browser_factory(["--ignore-certificate-errors"])  # the user accepted it
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(base + "/")
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    page.wait_for_selector("#tls-fingerprint", timeout=PAGE_WAIT_MS)
    assert certificate.fingerprint in page.locator("#tls-fingerprint").inner_text()
    screenshot(page, "dashboard-https")
    camera = browser.new_page()
    camera.on("pageerror", lambda exc: errors.append(str(exc)))
    camera.goto(base + "/camera")
    camera.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    assert camera.evaluate("window.isSecureContext")
    assert camera.evaluate("!!(navigator.mediaDevices && navigator.mediaDevices.getUserMedia)")
    camera.wait_for_function("document.querySelector('#video-state').innerText !== ''",
                             timeout=PAGE_WAIT_MS)
    assert "plain http" not in camera.locator("#video-state").inner_text()
    assert errors == []
