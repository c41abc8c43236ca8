"""Shot records (round trip, validation, the outcome rule) and the calibration fit."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from app.cli import main as cli_main
from physics import calibrate, simulate
from physics.bench_calibrate import simulated_records
from physics.calibrate.result import SYSTEMATIC_REL
from physics.errors import BadInput
from physics.jsonable import plain
from physics.params import Params
from physics.records import (
    ShotRecord,
    append_record,
    outcome_problem,
    read_records,
    record_json,
)

SPEED_TOL = 0.03  # relative: a power's speed from its ~10 records (8 of 30 with a known speed)


def _two_balls():
    balls = np.full((16, 2), np.nan)
    balls[0] = (0.5, 0.46)
    balls[3] = (1.2, 0.46)
    return balls


def test_record_round_trip_keeps_every_field_and_ignores_extra_keys(tmp_path):
    before = _two_balls()
    after = before.copy()
    after[0] = (1.0, 0.40)
    after[3] = np.nan
    path = tmp_path / "run" / "shots.jsonl"
    append_record(path, record_json(before, {"angle": 0.1, "power": 2, "x": 0.46, "y": 0.45},
                                    after, time="2026-12-15T05:00:00", photo="p1.jpg"))
    append_record(path, record_json(before, {"angle": 6.0, "speed": 1.7}, before))
    records, problems = read_records([path])
    assert problems == []
    assert len(records) == 2
    r = records[0]
    np.testing.assert_array_equal(r.before, before)
    np.testing.assert_array_equal(r.after, after)
    assert (r.angle, r.power, r.speed) == (0.1, 2, None)
    assert r.extra == {"x": 0.46, "y": 0.45}
    assert r.source == f"{path}:1"
    assert (records[1].power, records[1].speed) == (None, 1.7)
    assert json.loads(path.read_text().splitlines()[0])["photo"] == "p1.jpg"


def test_bad_lines_are_reported_with_file_and_line_and_good_lines_kept(tmp_path):
    good = json.dumps(record_json(_two_balls(), {"angle": 0.0, "power": 1}, _two_balls()))
    bad = {
        "not json": "{",
        "15 entries": json.dumps({"before": [None] * 15, "shot": {"angle": 0, "power": 1},
                                  "after": [None] * 16}),
        "power": good.replace('"power": 1', '"power": 4'),
        "no cue ball": json.dumps({"before": [None] * 16, "shot": {"angle": 0, "power": 1},
                                   "after": [None] * 16}),
        "no shot": json.dumps({"before": [None] * 16, "after": [None] * 16}),
    }
    path = tmp_path / "shots.jsonl"
    path.write_text("\n".join([good, *bad.values(), "", good]) + "\n")
    records, problems = read_records([path])
    assert len(records) == 2
    assert len(problems) == len(bad)
    for n, (what, line) in enumerate(zip(bad, problems, strict=True), start=2):
        assert line.startswith(f"{path}:{n}: "), what
        assert "hint:" in line
    assert "16 entries" in problems[1] and "1, 2 or 3" in problems[2]
    assert "cue ball" in problems[3] and "missing key" in problems[4]
    with pytest.raises(BadInput, match="not found"):
        read_records([tmp_path / "missing.jsonl"])


def test_outcome_rule_names_what_cannot_be_this_shots_outcome():
    params = Params()
    before = _two_balls()
    shot = dict(angle=0.0, power=1)

    def rec(after, angle=0.0):
        return ShotRecord(before=before, angle=angle, power=1, after=after)

    back = before.copy()
    back[0] = (0.9, 0.46)
    back[7] = (0.3, 0.3)
    assert "reappeared" in outcome_problem(rec(back), params)
    assert "cue ball did not move" in outcome_problem(rec(before.copy()), params)
    # Sent across the table (angle π/2: up and down between the long cushions, never near ball
    # 3 at x = 1.2), and ball 3 moved 5 cm: a hand.
    hand = before.copy()
    hand[0] = (0.5, 0.2)
    hand[3] = (1.25, 0.46)
    why = outcome_problem(rec(hand, angle=math.pi / 2), params)
    assert why is not None and "ball 3 moved 5.0 cm" in why
    # What the simulator itself gives is an outcome.
    out = simulate(before, [shot["angle"]], [params.power_speed(1)], params).final[0]
    assert outcome_problem(rec(out), params) is None


def test_too_few_records_say_how_many_more_to_record(tmp_path):
    records = [ShotRecord(before=_two_balls(), angle=0.0, power=1, after=_two_balls())] * 3
    with pytest.raises(BadInput) as err:
        calibrate.fit(records)
    assert "only 3 usable" in err.value.detail
    assert f"record ≥ {calibrate.MIN_RECORDS - 3} more shots" in err.value.hint
    path = tmp_path / "shots.jsonl"
    for r in records:
        append_record(path, r.to_json())
    assert cli_main(["calibrate", str(path), "--no-screen"]) == 2


def test_fit_recovers_the_power_speeds_and_writes_a_loadable_file(tmp_path):
    """30 records poolbot simulated on a table whose power 2 is 8 % slow and power 3 4 % fast,
    fitted from the defaults (the frictions and restitutions are the defaults'). The seed model:
    the fitted constants (``calibrate.CONSTANTS``) are still the seed model's; with the realistic
    model the speeds come out within about 4 %, short of this tolerance. The seed's pockets too
    (no facings, gone on the mouth line): with the default facings, hard shots that rattle out
    of the jaws make power 3's fit 8.6 % off on these records. Pinned: the records' seed (3) and
    the fit's (0, its default); on these records the speeds come out 1.6, −1.4, 0.1 % off."""
    seed_pockets = {f"{kind}_{key}": 0.0 for kind in ("corner", "side")
                    for key in ("facing_angle", "jaw_radius", "depth")}  # fmt: skip
    start = Params().with_values({"physics": {"model": "seed"}, "table": seed_pockets})
    true_speeds = (1.0, 2.3, 4.7)
    truth = start.with_values({"powers": {"speeds": list(true_speeds)}})
    records = simulated_records(30, truth, np.random.default_rng(3), known_speed=8, balls=(2, 3))
    result = calibrate.fit(records, start)  # every round: the weights settle in the later ones
    for p, true in enumerate(true_speeds):
        fitted = result.powers[p]
        assert fitted["observed"]
        assert abs(fitted["value"] / true - 1) < SPEED_TOL, (p + 1, fitted)
    assert result.residuals_after["cue_rest_mm_median"] < result.residuals_before[
        "cue_rest_mm_median"]
    text = calibrate.report(result)
    assert "physics.rolling_friction" in text and "first contact agrees" in text
    figures = json.loads(json.dumps(plain(result.to_json()), allow_nan=False))
    assert figures["powers"][1]["value"] == pytest.approx(result.powers[1]["value"])
    path = tmp_path / "fitted.toml"
    path.write_text(result.to_toml())
    loaded = Params.load(path)
    assert loaded.powers.speeds[1] == pytest.approx(result.powers[1]["value"], rel=1e-4)
    # The model error the planner gets never claims less than the fit's systematic part.
    model_rel = result.noise["model_rel"]
    assert model_rel["value"] >= SYSTEMATIC_REL
    assert model_rel["value"] == pytest.approx(math.hypot(model_rel["spread"], SYSTEMATIC_REL))
    assert loaded.noise.model_rel == pytest.approx(model_rel["value"], rel=1e-4)
    mu_r = result.constants["physics.rolling_friction"]
    if mu_r["observed"]:
        assert loaded.physics.rolling_friction == pytest.approx(mu_r["value"], rel=1e-4)


def test_records_the_table_state_noise_moves_weigh_less():
    """The table-state noise (``noise.position``) weighs each record: a shot that touches no
    ball keeps its full weight, a cut whose object ball runs into a cushion and on weighs less
    than a straight, soft full hit, and with no table-state noise every record weighs fully."""
    from physics.calibrate.constants import available
    from physics.calibrate.features import prepare
    from physics.calibrate.problem import Problem

    params = Params()
    alone = np.full((16, 2), np.nan)
    alone[0] = (0.6, 0.5)
    straight = _two_balls()
    cut = _two_balls()
    cut[3] = (1.2, 0.49)  # a cut of about 30°: the object ball's line turns with its centre
    shots = [(alone, 0.3, 1.0), (straight, 0.0, 1.0), (cut, 0.0, 3.0)]
    records = []
    for before, angle, speed in shots:
        after = simulate(before, [angle], [speed], params).final[0]
        records.append(ShotRecord(before=before, angle=angle, power=None, after=after,
                                  speed=speed))  # fmt: skip
    for noise, expect_identity in ((params.noise.position, False), (0.0, True)):
        start = params.with_values({"noise": {"position": noise}})
        prob = Problem(prepare(records), start, available(start), lambda *a: None)
        zeros = np.zeros(len(records))
        prob.table_noise(start, zeros, np.log([s for _, _, s in shots]))
        gains = [np.linalg.norm(w, 2) for w in prob.whiten]  # the largest weight kept
        smallest = [np.linalg.svd(w, compute_uv=False).min() for w in prob.whiten]
        np.testing.assert_allclose(prob.whiten[0], np.eye(4), atol=1e-9)
        assert max(gains) <= 1 + 1e-9
        if expect_identity:
            np.testing.assert_allclose(prob.whiten, np.broadcast_to(np.eye(4), (3, 4, 4)))
        else:
            assert smallest[2] < smallest[1] < 1.0, smallest


BOUNDED_CAP_TOL = 1e-9  # the bounded loss never exceeds c² (up to rounding)
SMALL_RESIDUAL_TOL = 0.01  # relative: both losses agree with s for s ≪ c²


def test_the_bounded_loss_caps_what_a_record_the_model_cannot_explain_adds():
    """Geman–McClure (the fit's later rounds) adds at most c² for any residual, and its weight
    falls as 1/s² (Cauchy's as 1/s), so records far off at the table-state noise's scale cannot
    outweigh the rest; near zero both are the plain squares."""
    from physics.calibrate.problem import CAUCHY, robust

    c2 = CAUCHY**2
    sq = np.array([1e-3, 1.0, 100.0, 1e4, 1e6])
    rho_b, w_b = robust(sq, bounded=True)
    rho_c, w_c = robust(sq, bounded=False)
    assert (rho_b <= c2 * (1 + BOUNDED_CAP_TOL)).all()
    assert rho_c[-1] > 5 * c2  # Cauchy keeps growing (logarithmically)
    np.testing.assert_allclose([rho_b[0], rho_c[0]], sq[0], rtol=SMALL_RESIDUAL_TOL)
    np.testing.assert_allclose([w_b[0], w_c[0]], 1.0, rtol=SMALL_RESIDUAL_TOL)
    # A record 100 σ off moves the bounded objective by almost nothing when it moves further.
    assert rho_b[-1] - rho_b[-2] < 0.01 * (rho_c[-1] - rho_c[-2])
    assert (np.diff(w_b) < 0).all() and (w_b <= w_c).all()


def test_polishing_some_records_leaves_the_others_and_never_raises_a_cost():
    """The fit re-searches only the records whose cost jumped in a step: polishing those moves
    no other record's aim or speed, keeps the others' evaluation, and lowers (or keeps) the
    polished records' costs."""
    from physics.calibrate.constants import available
    from physics.calibrate.features import prepare
    from physics.calibrate.jacobian import evaluate
    from physics.calibrate.problem import Problem
    from physics.calibrate.solve import polish

    params = Params()
    records = simulated_records(4, params, np.random.default_rng(2), known_speed=4, balls=(2, 3))
    prob = Problem(prepare(records), params, available(params), lambda *a: None)
    n = prob.n
    delta = np.full(n, math.radians(0.2))  # every shot 0.2° and 3 % off what was executed
    logv = np.log([r.speed * 1.03 for r in records])
    z = np.concatenate([np.zeros(prob.k), np.log(params.powers.speeds), delta, logv])
    full = evaluate(prob, z)
    z2, ev = polish(prob, z, evaluated=full, only=[1, 2])
    kept = [0, 3]
    for part in (prob.k + 3 + np.array(kept), prob.k + 3 + n + np.array(kept)):
        np.testing.assert_array_equal(z2[part], z[part])
    np.testing.assert_array_equal(ev[0][kept], full[0][kept])
    before, after = prob.record_costs(z, full[0]), prob.record_costs(z2, ev[0])
    assert (after[[1, 2]] <= before[[1, 2]]).all()
    np.testing.assert_array_equal(after[kept], before[kept])


SCALE_IDENTITY_TOL = 1e-12  # m per unit relative change: the identity is exact arithmetic


def test_derivatives_made_consistent_along_the_scale_direction():
    """After ``scale_consistent`` every record's linearised data change along the scale
    direction (speeds × (1 + ε), the scale frictions × (1 + 2ε)) is the measured one, however
    the single-constant derivatives were zeroed (here: rolling friction's zeroed for a chaotic
    record, whose speed slope is not), and the other constants' columns are untouched."""
    from types import SimpleNamespace

    from physics.calibrate.jacobian import scale_consistent

    rng = np.random.default_rng(0)
    n, k = 5, 4  # constants: rolling, sliding, spinning friction, a restitution
    values = np.array([0.01, 0.2, 0.0127, 0.9])
    ps = np.array([0.005, 0.1, 0.01, 0.05])
    prob = SimpleNamespace(values=lambda u: values + ps * u, ps=ps)
    jac = rng.normal(size=(n, 4, k))
    jac[2, :, 0] = 0.0  # zeroed: chaotic in rolling friction
    dl = rng.normal(size=(n, 4))
    along = 1e-3 * rng.normal(size=(n, 4))  # the scale direction barely moves the data
    kept = jac[:, :, 1:].copy()
    scale = np.array([0, 1, 2])
    scale_consistent(prob, np.zeros(k), jac, along, dl, scale)
    per_rel = 2 * values / ps
    linear = sum(jac[:, :, j] * per_rel[j] for j in scale) + dl
    np.testing.assert_allclose(linear, along, atol=SCALE_IDENTITY_TOL)
    np.testing.assert_array_equal(jac[:, :, 1:], kept)
