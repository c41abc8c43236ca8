"""The dashboard's stop button in headless Chromium: it is enabled (it reaches a real board too),
and a click sends the emergency stop over the link to the virtual robot's firmware."""

from __future__ import annotations

import time

PAGE_WAIT_MS = 15_000
WAIT = 30.0  # s: liveness bound on a loaded machine


def test_the_stop_button_stops_the_machine_over_the_link(live_server, browser_factory):
    base, services = live_server()
    events: list[dict] = []
    services.hub.listen(events.append)
    page = browser_factory().new_page()
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(base + "/")
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    assert page.locator("#btn-stop").is_enabled()
    page.click("#btn-stop")
    deadline = time.monotonic() + WAIT
    while not any(e["type"] == "robot" and e.get("event") == "stop" for e in events):
        assert time.monotonic() < deadline, "the firmware never got the stop"
        time.sleep(0.05)
    assert services.bridge.stop_state in ("sent", "receipted")
    page.wait_for_selector("#now-title:text('stopped')", timeout=PAGE_WAIT_MS)
    assert errors == []
