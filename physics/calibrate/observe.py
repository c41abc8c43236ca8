"""Whether these records observe each fitted figure to the target precision (``TARGET_REL``).

A constant the records determine to ±σ (1 σ) is within ``TARGET_REL`` of the truth with a
probability of ``P(|N(0, σ)| < TARGET_REL)``; the records observe it *to the target* when that
is at least 95 %: the 95 % interval of the fit lies within ±``TARGET_REL``. Two necessary
conditions of that are tested, and a figure passes when it meets both:

1. **The curvature** (:func:`curvature_ok`): ``Z95 · σ ≤ TARGET_REL`` (relative to the value),
   ``σ`` the fit's marginal uncertainty (the reduced Gauss–Newton matrix, the nuisances projected
   out and every other figure free: correlations included, or the robust sandwich where larger).
2. **The profile** (:func:`profile_rises`): the objective — ``−2 log`` of the likelihood with
   the priors, so that a change of it is a change of χ² — rises by at least ``Z95² = 3.84`` with
   the figure moved ``TARGET_REL`` up and, separately, down (the others held, every record's aim
   and speed fitted again: polished, and searched by the zoom grids where its cost jumped). This
   is the likelihood-ratio test at 95 %: a value ``TARGET_REL`` away is excluded. The curvature
   sees each record's aim and speed in their current basin only; where a figure changes which
   basin a record's shot is best in, the objective is flatter than the curvature says (the
   throw's ``b`` and the spinning friction on seed 1 of ``poolbot bench calibrate``: their fit
   ±3.0 and ±2.7 %, errors −11 and −10 %, the objective 5.7 higher with both at the truth, 12 %
   away). With the others held the profile is at most as flat as the full profile, so this too
   is a necessary condition only.

A figure that fails is still fitted and written (it is the records' best estimate); it is
reported "not observed to ±3 % by these records", with how far the objective rose.
"""

from __future__ import annotations

import math

import numpy as np

from physics.calibrate.jacobian import evaluate
from physics.calibrate.problem import Problem
from physics.calibrate.search import ZOOM, refine

TARGET_REL = 0.03  # the precision figures are tested for (and "record more" aims at), relative
Z95 = 1.959964  # two-sided 95 % quantile of the normal distribution
RISE_95 = Z95**2  # the χ² (1 degree of freedom) a 95 % likelihood-ratio test needs


def relative_sigmas(prob: Problem, z, sd) -> np.ndarray:
    """(k + 3,) each figure's 1 σ relative to its value: the constants, then the power speeds
    (``sd`` in the fit's units: prior σ, and log speed)."""
    vals = prob.values(z[: prob.k])
    return np.concatenate([sd[: prob.k] * prob.ps / np.maximum(np.abs(vals), 1e-12),
                           sd[prob.k : prob.k + 3]])  # fmt: skip


def curvature_ok(rel_sd, target: float) -> np.ndarray:
    """Condition 1: the fit's 95 % interval (``Z95`` × the marginal 1 σ) within ``target``."""
    return Z95 * np.asarray(rel_sd) <= target


def _moved(prob: Problem, z, j: int, factor: float):
    """``z`` with figure ``j`` (a constant, or ``k + p``: power ``p + 1``'s speed) × ``factor``;
    None where a bound leaves it no room."""
    k = prob.k
    out = z.copy()
    if j >= k:
        out[j] += math.log(factor)
        return out
    target = prob.values(z[:k])[j] * factor
    u = (target - prob.c0[j]) / prob.ps[j]
    if not prob.lo[j] <= u <= prob.hi[j]:
        return None
    out[j] = u
    return out


def with_others(prob: Problem, z, moved, j: int, system):
    """``moved`` (``z`` with figure ``j`` moved) with every other outer unknown moved to its
    conditional optimum under the curvature (``system = (A, nuisance_step)``, the reduced
    Gauss–Newton matrix and its nuisance update): ``Δ_others = Σ_(o,j) / Σ_(j,j) · Δ_j``, ``Σ``
    the inverse of ``A`` over the fitted unknowns, each record's aim and speed moved as the
    step implies. None where a bound stops another constant."""
    A, nuisance_step = system
    k, n = prob.k, prob.n
    free = np.concatenate([prob.active, np.ones(3, bool)])
    if not free[j]:
        return None
    idx = np.flatnonzero(free)
    cov = np.linalg.pinv(A[np.ix_(idx, idx)])
    col = cov[:, int(np.searchsorted(idx, j))]
    d_j = moved[j] - z[j]
    step = np.zeros(k + 3)
    step[idx] = col / col[int(np.searchsorted(idx, j))] * d_j
    out = z.copy()
    out[: k + 3] += step
    if ((out[:k] < prob.lo) | (out[:k] > prob.hi))[prob.active].any():
        return None
    dn = nuisance_step(step, 0.0) - nuisance_step(np.zeros(k + 3), 0.0)
    out[k + 3 : k + 3 + n] += dn[:, 0]
    out[k + 3 + n :] += dn[:, 1]
    return out


def profile_rises(prob: Problem, z, figures, target: float, jump: float, system=None) -> dict:
    """Condition 2: ``{j: (rise down, rise up)}``, the objective's rise with figure ``j`` moved
    ``target`` (relative) down and up, every record's aim and speed fitted again (polished; a
    record whose cost rose more than ``jump`` searched by the finer zoom grids and polished). A side
    a bound closes rises ``inf`` (the value is impossible).

    With ``system`` (see :func:`with_others`) each side is tried twice, the others held and the
    others moved to their conditional optimum, and the lower rise counts: both are upper bounds
    of the profile (the objective minimised over every other unknown, which a basin's change
    can make either the lower), the second far the tighter along a valley of several figures (the
    time scale: the decelerations and the speeds together). Seed 1 of ``poolbot bench
    calibrate``: the slice passed power 3's speed, 3.4 % off; with the others following, the
    objective rises only 1.8 with it 3 % higher."""
    from physics.calibrate.solve import merged, polish

    z, centre = polish(prob, z)
    cost = prob.cost(z, centre[0])
    per_record = prob.record_costs(z, centre[0])

    def rise(trial):
        trial, ev = polish(prob, trial)
        jumped = np.flatnonzero(prob.record_costs(trial, ev[0]) - per_record > jump)
        if len(jumped):
            trial = refine(prob, trial, ZOOM[1:], only=jumped)
            ev = merged(ev, evaluate(prob, trial, jumped), jumped)
            trial, ev = polish(prob, trial, evaluated=ev, only=jumped)
        return float(prob.cost(trial, ev[0]) - cost)

    out = {}
    for j in figures:
        rises = []
        for factor in (1 - target, 1 + target):
            trial = _moved(prob, z, j, factor)
            if trial is None:
                rises.append(math.inf)
                continue
            r = rise(trial)
            along = None if system is None else with_others(prob, z, trial, j, system)
            if along is not None:
                r = min(r, rise(along))
            rises.append(r)
        out[j] = tuple(rises)
        name = prob.consts[j].path if j < prob.k else f"power {j - prob.k + 1} speed"
        prob.say(f"    profile test {name}: objective {rises[0]:+.1f} at −{100 * target:.0f} %, "
                 f"{rises[1]:+.1f} at +{100 * target:.0f} % (95 %: {RISE_95:.2f})")  # fmt: skip
    return out


def to_target(prob: Problem, z, sd, target: float, jump: float, system=None):
    """Whether the records observe each figure (the constants, then the three power speeds) to
    ``target``: ``(ok (k + 3,) bool, rel_sd (k + 3,), rises {j: (down, up)})``. A constant left
    out of the fit (unobserved) and a power with no records are not tested (False)."""
    rel = relative_sigmas(prob, z, sd)
    ok = curvature_ok(rel, target)
    ok[: prob.k] &= prob.active
    has = [((prob.power_of == p) & np.isnan(prob.anchor)).any() for p in (1, 2, 3)]
    ok[prob.k :] &= np.array(has)
    rises = profile_rises(prob, z, np.flatnonzero(ok), target, jump, system)
    for j, (down, up) in rises.items():
        ok[j] = min(down, up) >= RISE_95
    return ok, rel, rises
