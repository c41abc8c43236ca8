"""Whether the records observe a fitted figure to the target precision (physics.calibrate.observe):
the fit's 95 % interval within it, and the objective's rise a target away (likelihood ratio)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from physics import simulate
from physics.calibrate import observe
from physics.calibrate.observe import RISE_95, Z95, curvature_ok, to_target
from physics.calibrate.result import TARGET_REL
from physics.params import Params
from physics.records import ShotRecord

BOUNDARY_EPS = 1e-9  # relative: just inside / outside the 95 % interval
NO_RISE_TOL = 1e-9  # objective: a constant no record acts on moves only its own prior


def test_the_curvature_condition_is_the_95_interval_within_the_target():
    """A 1 σ of TARGET_REL / 1.96 is just observed to the target; a hair more is not; the
    likelihood-ratio test's threshold is the 95 % χ² of one degree of freedom."""
    at = TARGET_REL / Z95
    ok = curvature_ok([at * (1 - BOUNDARY_EPS), at * (1 + BOUNDARY_EPS), 0.0], TARGET_REL)
    assert ok.tolist() == [True, False, True]
    assert math.isclose(RISE_95, 3.8415, rel_tol=1e-4)


def test_a_figure_is_observed_to_the_target_only_when_both_conditions_hold(monkeypatch):
    """The curvature's interval and the profile's rise on both sides are each necessary: a
    figure too uncertain by its curvature is not profiled, one whose objective rises too little
    on one side fails, a constant left out of the fit or a power with no records is never
    observed to the target."""
    k = 4
    c0 = np.array([1.0, 1.0, 1.0, 1.0])
    prob = SimpleNamespace(
        k=k, c0=c0, ps=np.full(k, 0.1), active=np.array([True, True, True, False]),
        values=lambda u: c0 + 0.1 * u, power_of=np.array([1, 1, 2]),
        anchor=np.full(3, np.nan), say=lambda *a: None,
    )  # fmt: skip
    # 1 σ (relative): 1 % (fine), 2 % (too wide: 3.9 % at 95 %), 1 %, 1 %; powers 1 % each.
    sd = np.array([0.1, 0.2, 0.1, 0.1, 0.01, 0.01, 0.01])
    profiled = []

    def rises(_prob, _z, figures, target, jump, *_system):
        profiled.extend(int(j) for j in figures)
        return {int(j): ((10.0, 2.0) if j == 2 else (10.0, 10.0)) for j in figures}

    monkeypatch.setattr(observe, "profile_rises", rises)
    ok, rel, got = to_target(prob, np.zeros(k + 3 + 6), sd, TARGET_REL, 2.0)
    np.testing.assert_allclose(rel, [0.01, 0.02, 0.01, 0.01, 0.01, 0.01, 0.01])
    assert profiled == [0, 2, 4, 5]  # not 1 (curvature), 3 (left out), 6 (power 3: no records)
    assert ok.tolist() == [True, False, False, False, True, True, False]
    assert got[2] == (10.0, 2.0)


def _rolls(n: int, params: Params):
    """``n`` records of the cue ball alone rolled down the table at soft known speeds."""
    records = []
    for i in range(n):
        before = np.full((16, 2), np.nan)
        before[0] = (0.4, 0.3 + 0.05 * i)
        speed = 0.45 + 0.01 * i
        after = simulate(before, [0.0], [speed], params).final[0]
        records.append(ShotRecord(before=before, angle=0.0, power=None, after=after,
                                  speed=speed))  # fmt: skip
    return records


def test_the_profile_rises_for_what_the_records_see_and_not_for_what_they_do_not():
    """Lone cue balls rolled at known speeds: rolling friction a target away is excluded (each
    record's speed, fitted again, pays for it through its known speed's prior), while the ball
    restitution, which no record's shot reaches, moves only its own prior (far below the
    test's 3.84: these records do not observe it)."""
    from physics.calibrate.constants import available
    from physics.calibrate.features import prepare
    from physics.calibrate.problem import Problem
    from physics.calibrate.solve import JUMP_COST

    params = Params()
    records = _rolls(8, params)
    prob = Problem(prepare(records), params, available(params), lambda *a: None)
    prob.sig_pos = 0.002
    paths = [c.path for c in prob.consts]
    roll, e_ball = paths.index("physics.rolling_friction"), paths.index("physics.restitution_ball")
    n = prob.n
    z = np.concatenate([np.zeros(prob.k), np.log(params.powers.speeds), np.zeros(n),
                        np.log([r.speed for r in records])])  # fmt: skip
    rises = observe.profile_rises(prob, z, [roll, e_ball], TARGET_REL, JUMP_COST)
    assert min(rises[roll]) >= RISE_95, rises
    prior = (TARGET_REL * prob.c0[e_ball] / prob.ps[e_ball]) ** 2
    np.testing.assert_allclose(rises[e_ball], prior, atol=NO_RISE_TOL)
    assert prior < RISE_95


def test_the_record_more_message_says_which_condition_failed_and_how_many_shots_would_do():
    """A figure too uncertain by its curvature: the shots that bring its 95 % interval to the
    target (uncertainty ∝ 1/√shots); one whose objective rose too little: the shots that bring
    the rise to 3.84 (rise ∝ shots); one whose objective fell: a floor ("at least")."""
    from physics.calibrate.result import _about, _more, _why

    wide = 2 * TARGET_REL / Z95  # twice the 95 % half-width: 4 × the shots, 3 × more
    assert "at 95 %" in _why(wide, None) and _about(wide, None) == "about"
    assert _more(10, wide) == 30
    fine = 0.5 * TARGET_REL / Z95
    assert _more(10, fine, (RISE_95 / 2, 10.0)) == 10  # half the rise needed: twice the shots
    assert "rises only" in _why(fine, (1.0, 10.0))
    assert "does not rise" in _why(fine, (-2.0, 10.0)) and _about(fine, (-2.0, 10.0)) == "at least"


def test_the_profile_moves_the_other_figures_to_their_conditional_optimum():
    """Two constants the records see almost only together (correlation 0.95): moved alone a
    step d costs the slice's ½ A₀₀ d²; with the other at its conditional optimum
    (``Σ₁₀ / Σ₀₀ · d``) only the profile's ½ d² / Σ₀₀, ten times less, and each record's shot
    moves as the step implies. A bound the other would cross gives no such trial."""
    k, n = 2, 1
    sigma = np.diag([1.0, 1.0, 0.5, 0.5, 0.5]) ** 2
    sigma[0, 1] = sigma[1, 0] = 0.95
    A = np.linalg.inv(sigma)
    prob = SimpleNamespace(k=k, n=n, active=np.array([True, True]), lo=np.full(k, -10.0),
                           hi=np.full(k, 10.0))  # fmt: skip

    def nuisance_step(step, mu):
        return np.array([[0.1 + step[1], 0.0]])  # the shot follows constant 1

    z = np.zeros(k + 3 + 2 * n)
    moved = z.copy()
    moved[0] = d = 0.5
    out = observe.with_others(prob, z, moved, 0, (A, nuisance_step))
    step = out[: k + 3] - z[: k + 3]
    np.testing.assert_allclose(step, sigma[:, 0] / sigma[0, 0] * d, atol=1e-12)
    np.testing.assert_allclose(out[k + 3], 0.95 * d, atol=1e-12)  # the shot moved with it
    profile, slice_ = 0.5 * step @ A @ step, 0.5 * A[0, 0] * d**2
    np.testing.assert_allclose(profile, 0.5 * d**2 / sigma[0, 0], rtol=1e-9)
    assert profile < slice_ / 10
    prob.hi[1] = 0.4  # the other constant would have to pass 0.4
    assert observe.with_others(prob, z, moved, 0, (A, nuisance_step)) is None
