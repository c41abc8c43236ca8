"""Browser-test fixtures: the real server on a free port (uvicorn in a thread) and Debian's
Chromium driven by Playwright. Chromium must be installed (``make deps-browser``); these tests
are never skipped — a missing browser is a failure with the command to fix it."""

from __future__ import annotations

import os
import shutil
import socket
import threading
import time

import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--no-first-run",
]
SERVER_START = 20.0  # s for uvicorn to listen


@pytest.fixture(scope="session")
def web_params(test_params):
    """The fast test parameters, with time for a browser page to answer a photo request."""
    return test_params.with_values({"serial": {"photo_timeout": 3.0}})


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def live_server(services_factory, web_params):
    """``start(**settings) -> (base_url, services)``: the app served by uvicorn on 127.0.0.1
    (the services are closed by ``services_factory`` after the server has stopped)."""
    import uvicorn

    from app.server.app import create_app

    running = []

    def start(**kw):
        kw.setdefault("params", web_params)
        kw.setdefault("seed", 3)
        port = _free_port()
        services = services_factory(port=port, **kw)
        config = uvicorn.Config(create_app(services=services), host="127.0.0.1", port=port,
                                log_level="warning", timeout_graceful_shutdown=1)
        server = uvicorn.Server(config)
        thread = threading.Thread(target=server.run, name="uvicorn", daemon=True)
        thread.start()
        running.append((server, thread, services))
        deadline = time.monotonic() + SERVER_START
        while not server.started:
            assert time.monotonic() < deadline, "the server did not start"
            time.sleep(0.05)
        return f"http://127.0.0.1:{port}", services

    yield start
    for server, thread, services in running:
        services.hub.close()  # ends the open event streams
        server.should_exit = True
        thread.join(timeout=10)


def _diagnosis(services) -> str:
    p = services.pipeline
    recent = [{k: v for k, v in e.items() if k not in ("plan", "sweep", "detection", "status")}
              for e in services.hub.history()[-25:]]
    return (f"timeline={p.timeline.to_json() if p.timeline else None} errors={list(p.errors)} "
            f"robot={services.robot.state if services.robot else None} events={recent}")


@pytest.fixture
def diagnosis():
    """``diagnosis(services) -> str``: what the server saw, for a failure message."""
    return _diagnosis


@pytest.fixture(scope="session")
def browser_factory():
    """``launch(extra_args) -> Browser``: headless Debian Chromium; closed at the end."""
    assert shutil.which("chromium") or os.path.exists(CHROMIUM), (
        "Debian's chromium is missing: run 'make deps-browser' (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    pw = sync_playwright().start()
    browsers = []

    def launch(extra_args=()):
        browser = pw.chromium.launch(executable_path=CHROMIUM,
                                     args=CHROMIUM_ARGS + list(extra_args))
        browsers.append(browser)
        return browser

    yield launch
    for b in browsers:
        b.close()
    pw.stop()


SCREENSHOTS = os.path.join(os.path.dirname(__file__), "..", "..", "out", "screenshots")


@pytest.fixture
def screenshot():
    """``screenshot(page, name)``: save the page as ``out/screenshots/NAME.png`` of the checkout
    (ignored by git) for a person to look at after the run; returns the path."""

    def save(page, name: str, full_page: bool = False) -> str:
        os.makedirs(SCREENSHOTS, exist_ok=True)
        path = os.path.abspath(os.path.join(SCREENSHOTS, f"{name}.png"))
        page.screenshot(path=path, full_page=full_page)
        return path

    return save
