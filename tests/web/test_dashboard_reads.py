"""The dashboard as a person reads it, in headless Chromium against the real server and virtual
robot: the layout at desktop and phone size, a shot explained (kind, score scale, runners-up
sorted and clickable, the chart's fixed scale with the chosen shot inside, predicted vs actual,
the replay, the history), a stuck machine explained with its way out, errors timed and
clearable, and nothing stale (another client's plan, the last rack's paths). Screenshots go to
``out/screenshots/``."""

from __future__ import annotations

import re

import httpx
import numpy as np

PAGE_WAIT_MS = 15_000
PIPELINE_WAIT_MS = 240_000  # the first plan of a process may compile the planner
DESKTOP = {"width": 1400, "height": 900}
PHONE = {"width": 390, "height": 844}
MIN_NUMBER_PX = 7.0  # a ball's number must be at least this tall on a phone to be read


def sparse_table(robot):
    balls = np.full((16, 2), np.nan)
    balls[0], balls[3], balls[11], balls[8] = (0.5, 0.46), (1.2, 0.5), (1.4, 0.25), (1.0, 0.72)
    robot.set_table(balls)
    return balls


def open_dashboard(browser, base, viewport=DESKTOP, on_console=None):
    page = browser.new_page(viewport=viewport)
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    if on_console:
        page.on("console", lambda msg: on_console(msg.text) if msg.type == "error" else None)
    page.goto(base + "/")
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    page.wait_for_selector("#link-events.up", timeout=PAGE_WAIT_MS)
    return page, errors


def test_layout_reads_at_desktop_and_phone_size(live_server, browser_factory, screenshot):
    base, services = live_server()
    sparse_table(services.robot)
    browser = browser_factory()
    failed = []  # a resource the page asked for and did not get (the favicon included)
    page, errors = open_dashboard(browser, base, DESKTOP, on_console=failed.append)
    page.wait_for_selector("pool-table .ball[data-ball='8']", timeout=PAGE_WAIT_MS)
    for button in ("#btn-shot", "#btn-move", "#btn-cancel", "#btn-rack"):
        box = page.locator(button).bounding_box()
        assert box["y"] + box["height"] <= DESKTOP["height"], (button, box)
    labels = page.locator("pool-table .pocket-label")
    assert sorted(labels.all_text_contents()) == [str(p) for p in range(6)]
    # Pocket 0 is at the origin, drawn bottom-left; pocket 3 (L, W) top-right.
    p0 = page.locator(".pocket-label[data-pocket='0']").bounding_box()
    p3 = page.locator(".pocket-label[data-pocket='3']").bounding_box()
    assert p0["x"] < p3["x"] and p0["y"] > p3["y"]
    assert "waiting for the first table state" not in page.locator("#table-caption").inner_text()
    assert page.locator("#now").get_attribute("data-kind") == "ok"
    screenshot(page, "dashboard-desktop")

    phone, phone_errors = open_dashboard(browser, base, PHONE)
    phone.wait_for_selector("pool-table .ball[data-ball='8']", timeout=PAGE_WAIT_MS)
    assert phone.evaluate("document.documentElement.scrollWidth") <= PHONE["width"]
    number = phone.locator("pool-table .ball[data-ball='3'] text").bounding_box()
    assert number["height"] >= MIN_NUMBER_PX, number
    screenshot(phone, "dashboard-phone", full_page=True)
    assert errors == [] and phone_errors == []
    assert failed == [], failed


def test_a_shot_is_explained_and_replayed(live_server, browser_factory, screenshot, diagnosis):
    base, services = live_server()
    sparse_table(services.robot)
    page, errors = open_dashboard(browser_factory(), base, DESKTOP)
    page.click("#btn-shot")
    try:
        page.wait_for_selector("#history button.hist", timeout=PIPELINE_WAIT_MS)
    except Exception as exc:
        raise AssertionError(f"no shot played; server: {diagnosis(services)}") from exc
    # The kind of shot in words, its figure labelled by what it is, the score with its scale.
    assert page.locator("#link-planner").inner_text() == "planner"  # it planned: not "cold"
    kind = page.locator("#shot-kind").inner_text()
    label = page.locator("#shot-success-label").inner_text()
    assert kind.startswith(("pot attempt", "position shot", "safety")), kind
    assert (label == "success") == kind.startswith("pot attempt"), (kind, label)
    assert "a ball potted" in page.locator("#score-scale").inner_text()
    # Predicted vs actual, side by side, after the table came back.
    assert page.locator("#pred-pots").inner_text() != "–"
    assert page.locator("#act-pots").inner_text() != "–"
    assert page.locator("#outcome").get_attribute("data-match") in ("yes", "no")
    assert page.locator("#act-first").inner_text() not in ("–", "not reported")
    # Runners-up: best first, each saying what it is; a click draws it on the table.
    alts = page.locator("#alternatives button.alt")
    scores = [float(re.match(r"(-?\d+\.\d+)", t).group(1)) for t in alts.all_inner_texts()]
    assert scores == sorted(scores, reverse=True)
    if scores:
        assert re.search(r"pot attempt|position shot|safety", alts.first.inner_text())
        alts.first.click()
        assert "runner-up drawn" in page.locator("#table-caption").inner_text()
        alts.first.click()
    # The chart: a fixed, labelled scale, the chosen shot inside the plot.
    page.wait_for_selector("score-chart path.series.power-3", timeout=PIPELINE_WAIT_MS)
    chart = page.locator("score-chart svg")
    assert "score" in chart.inner_html() and "aim" in chart.inner_html()
    ticks = [t for t in page.locator("score-chart text.tick").all_text_contents()
             if re.fullmatch(r"[+-]?\d", t)]
    assert ticks[0] == "-3" and ticks[-1] == "+4"  # web/chart.js SCORE_RANGE
    dot = page.locator("score-chart .chosen-dot")
    assert dot.count() == 1
    cy = float(dot.get_attribute("cy"))
    assert 0 < cy < float(chart.get_attribute("viewBox").split()[3])
    label = page.locator("score-chart .chosen-label").bounding_box()
    legend = page.locator("score-chart g.legend").bounding_box()
    assert (label["y"] >= legend["y"] + legend["height"]
            or label["x"] >= legend["x"] + legend["width"]), ("the label hides the legend",
                                                             label, legend)
    screenshot(page, "dashboard-shot-explained")
    # The replay moves the balls along the predicted paths, then puts the table back.
    page.click("#btn-replay")
    page.wait_for_selector("pool-table[data-replaying='1']", timeout=PAGE_WAIT_MS)
    page.wait_for_selector("pool-table:not([data-replaying])", timeout=PIPELINE_WAIT_MS)
    # And along the paths the virtual robot's stroke really took.
    page.click("#btn-replay-actual")
    page.wait_for_selector("pool-table[data-replaying='1']", timeout=PAGE_WAIT_MS)
    assert "really played" in page.locator("#table-caption").inner_text()
    page.wait_for_selector("pool-table:not([data-replaying])", timeout=PIPELINE_WAIT_MS)
    # A new rack: the last rack's paths go.
    page.click("#btn-rack")
    page.wait_for_function("document.querySelector('#table-caption').innerText"
                           ".includes('break')", timeout=PIPELINE_WAIT_MS)
    assert page.locator("pool-table .plan").count() == 0
    assert errors == []


def test_another_clients_plan_does_not_replace_the_robots(live_server, browser_factory):
    base, services = live_server()
    balls = sparse_table(services.robot)
    page, errors = open_dashboard(browser_factory(), base, DESKTOP)
    rows = [None if np.isnan(x) else [float(x), float(y)] for x, y in balls]
    answer = httpx.post(base + "/api/plan", json={"balls": rows}, timeout=PIPELINE_WAIT_MS / 1000)
    assert answer.status_code == 200, answer.text
    page.wait_for_selector("#other-plan:not([hidden])", timeout=PAGE_WAIT_MS)
    assert "another client" in page.locator("#other-plan").inner_text()
    assert page.locator("#shot-kind").inner_text() == "–"
    assert page.locator("pool-table .plan").count() == 0
    page.reload()  # a fresh page does not take it for the robot's either
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    page.wait_for_selector("#link-events.up", timeout=PAGE_WAIT_MS)
    assert page.locator("#shot-kind").inner_text() == "–"
    assert errors == []


def test_a_stuck_machine_is_explained_with_its_way_out(live_server, browser_factory,
                                                       screenshot, diagnosis):
    base, services = live_server()
    sparse_table(services.robot)
    services.camera.source = lambda: b"\x89PNG\r\n\x1a\n not a photo"  # vision cannot read it
    page, errors = open_dashboard(browser_factory(), base, DESKTOP)
    page.click("#btn-shot")
    try:
        page.wait_for_selector("#now[data-kind='error']", timeout=PIPELINE_WAIT_MS)
    except Exception as exc:
        raise AssertionError(f"no stuck state shown; server: {diagnosis(services)}") from exc
    now = page.locator("#now").inner_text()
    assert "will not come" in now or "stopped with an error" in now, now
    assert "cancel" in now
    # The error has its time and can be cleared; a reload shows the same explanation.
    first = page.locator("#errors li.error").first
    assert re.match(r"\d\d:\d\d:\d\d", first.locator(".when").inner_text())
    screenshot(page, "dashboard-stuck")
    page.reload()
    page.wait_for_selector("#now[data-kind='error']", timeout=PAGE_WAIT_MS)
    assert "cancel" in page.locator("#now").inner_text()
    page.click("#btn-cancel")
    page.wait_for_function("document.querySelector('#now').dataset.kind !== 'error'",
                           timeout=PAGE_WAIT_MS)
    page.click("#btn-clear-errors")
    assert page.locator("#errors li.error").count() == 0
    page.reload()
    page.wait_for_selector("body[data-ready='1']", timeout=PAGE_WAIT_MS)
    assert page.locator("#errors li.error").count() == 0
    assert errors == []
