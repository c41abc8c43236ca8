"""The dashboard's calibration card in headless Chromium against the real server and virtual
robot: a shot record (a receipted shot's, at the next photo) shown live as it is written;
calibrate now with too few records says how many more to record; with enough, the fitted
values, their uncertainty (marked where the records do not observe them to ±3 %), the constants
held at their start and the residuals before and after."""

from __future__ import annotations

import numpy as np

from physics import simulate
from tests.app.test_calibration import record_shots
from tests.web.test_dashboard import PAGE_WAIT_MS, PIPELINE_WAIT_MS, open_dashboard, sparse_table


def calibrate_now(page, cal, state: str) -> None:
    """Press calibrate now and wait for the card's state (the server's status on failure)."""
    page.click("#cal-fit")
    try:
        page.wait_for_selector(f"#cal-state[data-state='{state}']", timeout=PIPELINE_WAIT_MS)
    except Exception as exc:
        raise AssertionError(f"calibration: {cal.status()}; card: "
                             f"{page.locator('#cal-state').inner_text()}") from exc


def test_calibration_card_counts_records_and_explains_too_few(live_server, browser_factory):
    base, services = live_server()
    sparse_table(services.robot)
    page, errors = open_dashboard(browser_factory(), base)
    page.wait_for_selector("#calibration-card[data-ready='1']", timeout=PAGE_WAIT_MS)
    records = page.locator("#cal-records")
    assert records.inner_text().startswith("0 shots recorded")
    assert "not calibrated yet" in page.locator("#cal-state").inner_text()
    assert page.locator("#cal-values-body tr[data-key]").count() == 0
    assert "sliding_friction" in page.locator("#cal-values-body").inner_text()

    # The pipeline's hooks, as at two photos with a receipted shot between them (two plans of
    # the virtual robot take minutes on a loaded 2-core machine; tests/app covers the route).
    cal = services.pipeline.calibration
    before = services.robot.balls.copy()
    cal.seen(before, "0001-mcu")
    cal.sent({"x": 0.45, "y": 0.46, "angle": 0.0, "power": 1}, "0001-mcu")
    after = simulate(before, [0.0], [services.planner.params.power_speed(1)],
                     services.planner.params).final[0]
    cal.seen(after, "0002-mcu")
    # The shot's record (kept, or left out with why), shown live.
    try:
        page.wait_for_function(
            "() => /^1 shot recorded|, 1 left out$/.test("
            "document.getElementById('cal-records').textContent)", timeout=PIPELINE_WAIT_MS)
    except Exception as exc:
        raise AssertionError(f"no record shown; calibration: {cal.status()}") from exc
    assert cal.records + cal.left_out_count == 1
    if cal.left_out_count:
        assert "left out:" in page.locator("#cal-left-out").inner_text()

    calibrate_now(page, cal, "failed")
    text = page.locator("#cal-state").inner_text()
    assert f"only {cal.records} usable" in text and "record ≥" in text, text
    assert not page.locator("#cal-fit").is_disabled()
    assert errors == []


def test_calibrate_now_shows_the_fit(live_server, browser_factory):
    from physics.calibrate import MIN_RECORDS

    base, services = live_server()
    cal = services.pipeline.calibration
    record_shots(cal, services.planner.params, MIN_RECORDS + 2, np.random.default_rng(11))
    page, errors = open_dashboard(browser_factory(), base)
    page.wait_for_selector("#calibration-card[data-ready='1']", timeout=PAGE_WAIT_MS)
    calibrate_now(page, cal, "done")
    fit = cal.status()["fit"]
    # The table read at one moment (each calibration event redraws it).
    table = page.evaluate("() => Object.fromEntries([...document.querySelectorAll("
                          "'#cal-values-body tr[data-key]')].map((tr) => [tr.dataset.key, "
                          "[...tr.cells].map((td) => td.textContent)]))")  # fmt: skip
    assert set(fit["constants"]) | set(fit["held"]) == set(table), table
    for path, c in fit["constants"].items():
        spread = table[path][3]
        if not c["observed"]:
            assert spread == "unobserved", (path, spread)
        else:  # its 1 sigma, and the mark where the records do not see it to the target
            assert ("not to ±3 %" in spread) == (c["to_target"] is False), (path, spread, c)
    for path in fit["held"]:
        assert table[path][3] == "held", (path, table[path])
    powers = page.locator("#cal-values-body").inner_text()
    assert all(f"power {i} speed" in powers for i in (1, 2, 3))
    assert not page.locator("#cal-residuals").is_hidden()
    assert page.locator("#cal-residuals-body tr").count() > 0
    assert "calibrated in" in page.locator("#cal-state").inner_text()
    assert errors == []
