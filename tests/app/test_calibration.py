"""The server's shot records and calibration routes (``app.server.calibration``): a record per
executed shot at the next photo, the records that cannot be their shot's outcome left out with
the reason, calibrate now refusing too few records, and a fitted file applied without restart."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.server.app import create_app
from app.server.routes.calibration import CalibrationOut
from physics import simulate
from physics.records import read_records

WAIT_S = 120.0  # for the calibration thread (it screens each record with a batch of shots)


def _two_balls():
    balls = np.full((16, 2), np.nan)
    balls[0] = (0.5, 0.46)
    balls[3] = (1.2, 0.46)
    return balls


def _wait(predicate, what):
    deadline = time.monotonic() + WAIT_S
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


def record_shots(cal, params, shots: int, rng) -> None:
    """``shots`` shots played as the virtual robot plays them (its noise model, its physics) on
    small random layouts, through the server's shot-record path: a photo, the shot sent, the
    next photo; each record waited for."""
    from physics import noise
    from physics.bench_calibrate import random_aim
    from physics.layouts import random_layout

    first = cal.records + cal.left_out_count
    for k in range(shots):
        before = random_layout(params, rng, 3)
        power = k % 3 + 1
        shot = {"x": 0.0, "y": 0.0, "angle": random_aim(before, rng, params), "power": power}
        angle, speed = noise.executed(shot["angle"], params.power_speed(power), params.noise,
                                      rng)  # fmt: skip
        after = simulate(before, [float(angle)], [float(speed)], params).final[0]
        cal.seen(before, f"{2 * k:04d}-mcu")
        cal.sent(shot, f"{2 * k:04d}-mcu")
        cal.seen(after, f"{2 * k + 1:04d}-mcu")
        _wait(lambda k=k: cal.records + cal.left_out_count == first + k + 1, "no record written")


def test_a_record_is_written_at_the_next_photo_and_a_moved_ball_left_out(services_factory):
    services = services_factory()
    cal = services.pipeline.calibration
    params = services.planner.params
    before = _two_balls()
    shot = {"x": 0.45, "y": 0.46, "angle": 0.0, "power": 1}
    after = simulate(before, [0.0], [params.power_speed(1)], params).final[0]
    cal.seen(before, "0001-mcu")
    cal.sent(shot, "0001-mcu")
    cal.seen(after, "0002-mcu")  # the next photo: the record's after state
    _wait(lambda: cal.records == 1, "no record written")
    records, problems = read_records([cal.records_path], params)
    assert problems == [] and len(records) == 1
    np.testing.assert_allclose(records[0].after[0], after[0])
    line = json.loads(cal.records_path.read_text().splitlines()[0])
    assert line["before_item"] == "0001-mcu" and line["after_item"] == "0002-mcu"
    # A shot sent across the table, and ball 3 moved 5 cm: a hand, not this shot.
    hand = before.copy()
    hand[0] = (0.5, 0.2)
    hand[3] = (1.25, 0.46)
    cal.seen(before, "0004-mcu")
    cal.sent({**shot, "angle": np.pi / 2}, "0004-mcu")
    cal.seen(hand, "0005-mcu")
    _wait(lambda: cal.left_out_count == 1, "the moved ball was not left out")
    assert "ball 3 moved 5.0 cm" in cal.left_out[-1] and cal.records == 1
    # A shot with no photo of its own table state is not recorded.
    cal.sent(shot, "0009-mcu")
    cal.seen(after, "0010-mcu")
    time.sleep(0.2)
    assert cal.records == 1 and cal.left_out_count == 1


def test_calibration_routes_refuse_too_few_records_and_reload_a_fitted_file(services_factory):
    services = services_factory()
    with TestClient(create_app(services=services)) as client:
        _routes(client, services)


def _routes(client, services):
    status = client.get("/api/calibration").json()
    CalibrationOut.model_validate(status)
    assert status["records"] == 0 and status["fit_state"] == "idle"
    assert "sliding_friction" in status["current"]["physics"]
    assert client.post("/api/calibration/fit").json()["fit_state"] in ("running", "failed")
    cal = services.pipeline.calibration
    _wait(lambda: cal.fit_state != "running", "the fit did not end")
    status = client.get("/api/calibration").json()
    assert status["fit_state"] == "failed" and "only 0 usable" in status["fit_error"]
    # No fitted file yet: 404 with what to do.
    r = client.post("/api/calibration/reload")
    assert r.status_code == 404 and "calibrate now" in r.json()["hint"]
    (services.store.root / "fitted.toml").write_text(
        "[physics]\nrolling_friction = 0.0123\n[powers]\nspeeds = [1.1, 2.4, 4.4]\n")
    r = client.post("/api/calibration/reload")
    assert r.status_code == 200, r.json()
    CalibrationOut.model_validate(r.json())
    assert services.planner.params.physics.rolling_friction == pytest.approx(0.0123)
    assert services.planner.params.powers.speeds == (1.1, 2.4, 4.4)
    assert r.json()["applied"] == f"{services.store.name}/fitted.toml"
    assert r.json()["current"]["physics"]["rolling_friction"] == pytest.approx(0.0123)
    for bad in ({"file": "../../etc/passwd.toml"}, {"file": "x/y.txt"}, {"file": 3}):
        r = client.post("/api/calibration/reload", json=bad)
        assert r.status_code == 400 and r.json()["error"] == "bad_name", bad
    (services.store.root / "other.toml").write_text("[serial]\nbaudrate = 9600\n")
    r = client.post("/api/calibration/reload", json={"file": f"{services.store.name}/other.toml"})
    assert r.status_code == 400 and "only physics, powers, noise" in r.json()["hint"]


def test_records_the_server_writes_are_read_and_fitted_by_poolbot_calibrate(services_factory,
                                                                             tmp_path):
    """End to end: shots played as the virtual robot plays them (its noise model, its physics),
    recorded by the server's shot-record path (a photo, the shot sent, the next photo), then
    ``poolbot calibrate`` on the run's ``shots.jsonl``: every record read and kept, a fit, a
    parameters file that loads."""
    from app.cli import main as cli_main
    from physics.calibrate import MIN_RECORDS
    from physics.params import Params

    services = services_factory()
    cal = services.pipeline.calibration
    shots = MIN_RECORDS + 2
    record_shots(cal, services.planner.params, shots, np.random.default_rng(11))
    assert cal.records == shots, cal.left_out
    out = tmp_path / "fitted.toml"
    assert cli_main(["calibrate", str(cal.records_path), "-o", str(out), "--json"]) == 0
    fitted = Params.load(out)
    text = out.read_text()
    assert f"from {shots} shot records" in text and "[powers]" in text
    assert len(fitted.powers.speeds) == 3 and all(v > 0 for v in fitted.powers.speeds)
