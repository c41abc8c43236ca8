"""The dashboard in headless Chromium against the real server and virtual robot: it loads, draws
the table, and a take-shot pressed on it goes through the whole pipeline while the page shows
the balls, the chosen shot and the timeline — live, without reloading."""

from __future__ import annotations

import numpy as np

PAGE_WAIT_MS = 15_000
PIPELINE_WAIT_MS = 240_000  # the first plan of a process may compile the planner
PHONE = {"width": 390, "height": 844}  # a phone screen, CSS px


def sparse_table(robot):
    balls = np.full((16, 2), np.nan)
    balls[0], balls[3], balls[11], balls[8] = (0.5, 0.46), (1.2, 0.5), (1.4, 0.25), (1.0, 0.72)
    robot.set_table(balls)
    return balls


def open_dashboard(browser, base, viewport=None):
    page = browser.new_page(viewport=viewport)
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(base + "/")
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    page.wait_for_selector("#link-events.up", timeout=PAGE_WAIT_MS)
    return page, errors


def test_dashboard_loads_and_draws_the_table(live_server, browser_factory):
    base, services = live_server()
    sparse_table(services.robot)
    page, errors = open_dashboard(browser_factory(), base)
    # hello → the robot's table: 4 balls, numbered, in the SVG.
    page.wait_for_selector("pool-table svg .ball[data-ball='8']", timeout=PAGE_WAIT_MS)
    assert page.locator("pool-table .ball").count() == 4
    assert page.locator("pool-table .ball[data-ball='3'] text").text_content() == "3"
    assert page.locator("#link-mcu").get_attribute("class").split()[-1] == "up"
    assert not page.locator("#btn-shot").is_disabled()
    assert errors == []


def test_take_shot_on_the_dashboard_runs_the_pipeline(live_server, browser_factory,
                                                       diagnosis):
    base, services = live_server()
    sparse_table(services.robot)
    page, errors = open_dashboard(browser_factory(), base, PHONE)
    page.click("#btn-shot")
    try:
        head = page.wait_for_selector(".timeline-head:not(.outcome-running)",
                                      timeout=PIPELINE_WAIT_MS)
    except Exception as exc:
        raise AssertionError(f"no outcome on the dashboard; server: {diagnosis(services)}") from exc
    assert "outcome-sent" in head.get_attribute("class"), diagnosis(services)
    for stage in ("request", "photo", "vision", "plan", "sent", "receipt"):
        cls = page.locator(f".stage[data-stage='{stage}']").get_attribute("class")
        assert "stage-done" in cls, (stage, cls)
        assert "ms" in page.locator(f".stage[data-stage='{stage}'] .stage-time").inner_text()
    # The chosen shot on the table: cue line, end-effector; its numbers beside it.
    assert page.locator("pool-table .plan .cue-line").count() == 1
    assert page.locator("pool-table .plan .effector").count() == 1
    assert page.locator("#shot-angle").inner_text().endswith("°")
    assert page.locator("#shot-success").inner_text().endswith("%")
    # The photo with its detections arrived too, and later the chart of score over angle.
    page.wait_for_selector("#photo:not([hidden])", timeout=PAGE_WAIT_MS)
    page.wait_for_selector("score-chart path.series.power-3", timeout=PIPELINE_WAIT_MS)
    # Usable on a phone: nothing wider than the screen.
    width = page.evaluate("document.documentElement.scrollWidth")
    assert width <= PHONE["width"], width
    assert errors == []
