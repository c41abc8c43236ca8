"""The fit: a global search, then Levenberg–Marquardt rounds with the nuisances projected out.

:func:`fit` runs the global search (physics.calibrate.search), a start scan of every record's
aim and speed, and ``ROUNDS`` of Levenberg–Marquardt on all records. Each round starts with every
record's aim and speed refined by the zoom grids and polished by Gauss–Newton steps of the
nuisances alone; between rounds the σ's are estimated again and, after the first, a constant the
records do not observe is put back to its starting value and left out (:func:`drop_unobserved`:
of a degenerate pair, one is kept). The aim and speed σ's stay the noise model's until the last
round (estimated earlier, from offsets a wrong model inflates, they widen the priors and hide
the constants the offsets pay for). A step that makes a record's cost jump (it crossed an
outcome's edge: a ball now dropping, a contact missed) has that record's shot searched again
(and only that record's). From round ``BOUNDED_FROM`` on the loss is bounded (Geman–McClure):
the first rounds, Cauchy, anneal σ_pos from 20 mm while far records still pull; the later ones
leave the records the model cannot explain out of the balance. Before the last round
(:func:`profile_step`) the two constants known worst are tried a step up and down with every
record's shot searched again, which a step on the curvature does not do. From the bounded
rounds on, each round's search of every record's shot starts with the wide grid over the noise
model's range (physics.calibrate.search.rescan), for a shot stuck in another basin. After the
last round: which figures these records observe to the target precision
(physics.calibrate.observe).
"""

from __future__ import annotations

import math
import time

import numpy as np

from physics.calibrate.constants import available
from physics.calibrate.features import prepare
from physics.calibrate.jacobian import constant_jacobian, evaluate, record_system, reduced_system
from physics.calibrate.observe import to_target
from physics.calibrate.problem import START_SIGMA_POS, Problem
from physics.calibrate.result import (
    TARGET_REL,
    FitResult,
    build_result,
    sandwich_sigmas,
    sigmas,
)
from physics.calibrate.search import (
    SCAN_ANGLES,
    SCAN_IMPLIED,
    SCAN_SPEEDS,
    SEARCH_SIGMA_POS,
    SEARCH_STEPS,
    ZOOM,
    global_search,
    refine,
    rescan,
    scan,
)
from physics.errors import BadInput
from physics.params import Params
from physics.records import ShotRecord

MIN_RECORDS = 10  # fewer usable records give no fit
# Levenberg–Marquardt iterations of each round. Each round's σ_pos is the last one's residual
# spread, so the rounds anneal it (20 mm, then about 12, 6, 4, 2, 1.5 on 100 records): three
# rounds ended at 11 mm, the objective still falling, the restitutions and the nose 6–9 % off
# (seed 0); six end near the table-state noise's own spread, those within 1.6 %.
ROUNDS = (8, 4, 4, 4, 4, 4)
POLISH_ITERATIONS = 2  # Gauss–Newton steps of the nuisances after a round's grids
TRIAL_POLISH = 1  # ... and after each trial step of the outer unknowns
JUMP_COST = 2.0  # a record whose cost rises more than this in a step is searched again
LM_TRIES = 6  # damping increases (× 5) tried before a round stops
# From this round on (σ_pos below about 8 mm) the loss is bounded (Geman–McClure, see
# physics.calibrate.problem.robust): a record the model cannot explain at the table-state
# noise's scale (a path of many cushions and contacts, chaotic in every constant) then adds at
# most c² whatever the constants, where under the Cauchy loss it adds c² ln(1 + s/c²), which
# still changes by tens as a 5 % change of the scale (μ_s, μ_r, speed²) moves it by
# centimetres: such records outweighed the ten known speeds and the fit wandered along the
# scale (from the truth itself to +9 % μ_r, seed 0). Bounded from the start, far records never
# pull and σ_pos does not anneal (15 mm after six rounds).
BOUNDED_FROM = 2
PROFILE_CONSTANTS = 2  # constants profiled before the last round (profile_step) ...
PROFILE_STEP = 0.04  # ... each this much up and down, relative
OBSERVED = 0.5  # a constant is observed when its uncertainty is below this × its prior σ


def best_of(prob: Problem, candidates: list):
    """Of several ``z`` that differ in the nuisances only, each record's best (all evaluated in
    one batch each), with its evaluation."""
    k, n = prob.k, prob.n
    z = candidates[0].copy()
    best = evaluate(prob, z)
    for other in candidates[1:]:
        new = evaluate(prob, other)
        better = prob.record_costs(other, new[0]) < prob.record_costs(z, best[0])
        for part, fresh in zip(best[:3], new[:3], strict=True):
            part[better] = fresh[better]
        best = (*best[:3], [b if ok else a for a, b, ok in zip(best[3], new[3], better,
                                                                strict=True)])  # fmt: skip
        idx = np.flatnonzero(better)
        z[k + 3 + idx] = other[k + 3 + idx]
        z[k + 3 + n + idx] = other[k + 3 + n + idx]
    return z, best


def polish(prob: Problem, z, iterations: int = POLISH_ITERATIONS, evaluated=None, only=None):
    """Every record's nuisances (or those of the records ``only``) by Gauss–Newton steps with
    the outer unknowns held (three shots a record a step, one batch), a record keeping a step
    only where it lowers its cost (``evaluated``: ``z``'s evaluation of every record, when
    known)."""
    z = z.copy()
    k, n = prob.k, prob.n
    idx = np.arange(n) if only is None else np.asarray(only, int)
    data, da, dl, keys = evaluate(prob, z) if evaluated is None else evaluated
    data, da, dl, keys = data.copy(), da.copy(), dl.copy(), list(keys)
    for _ in range(iterations):
        if not len(idx):
            break
        w = prob.residuals(z, data)[0]
        trial = z.copy()
        for i in idx:
            r, jn, _ = record_system(prob, i, z, data, da, dl, np.zeros((n, 4, k)), w)
            step = -np.linalg.solve(jn.T @ jn + 1e-12 * np.eye(2), jn.T @ r)
            trial[k + 3 + i] += step[0]
            trial[k + 3 + n + i] += step[1]
        new = evaluate(prob, trial, None if only is None else idx)
        trial_data = data.copy()
        trial_data[idx] = new[0]
        better = (prob.record_costs(trial, trial_data) < prob.record_costs(z, data))[idx]
        if not better.any():
            break
        take = idx[better]
        for part, fresh in zip((data, da, dl), new[:3], strict=True):
            part[take] = fresh[better]
        for j in np.flatnonzero(better):
            keys[idx[j]] = new[3][j]
        z[k + 3 + take] = trial[k + 3 + take]
        z[k + 3 + n + take] = trial[k + 3 + n + take]
    return z, (data, da, dl, keys)


def merged(full, part, idx):
    """An evaluation of every record (``full``) with records ``idx`` replaced by ``part``
    (their evaluation, in that order)."""
    data, da, dl, keys = full[0].copy(), full[1].copy(), full[2].copy(), list(full[3])
    idx = np.asarray(idx, int)
    data[idx], da[idx], dl[idx] = part[0], part[1], part[2]
    for j, i in enumerate(idx):
        keys[i] = part[3][j]
    return data, da, dl, keys


def bounded_step(prob: Problem, z, H, g, mu) -> np.ndarray:
    """The damped Gauss–Newton step of the outer unknowns; a constant the step would push past
    its bound is held there and the step solved again without it (an active set)."""
    k = prob.k
    free = np.ones(k + 3, bool)
    free[:k] = prob.active
    step = np.zeros(k + 3)
    for _ in range(k + 1):
        Hf = H[np.ix_(free, free)]
        step[:] = 0.0
        step[free] = np.linalg.solve(Hf + mu * np.diag(np.diag(Hf)) + 1e-9 * np.eye(len(Hf)),
                                     -g[free])  # fmt: skip
        out = free[:k] & ((z[:k] + step[:k] < prob.lo) | (z[:k] + step[:k] > prob.hi))
        if not out.any():
            break
        free[:k] &= ~out
    step[:k] = np.clip(z[:k] + step[:k], prob.lo, prob.hi) - z[:k]
    return step


def solve(prob: Problem, z, iterations: int):
    """``iterations`` Levenberg–Marquardt steps of the outer unknowns from ``z``."""
    k, n = prob.k, prob.n
    data, da, dl, keys = evaluate(prob, z)
    cost = prob.cost(z, data)
    mu = 1e-2
    jac = constant_jacobian(prob, z, data, keys)
    H, g, nuisance_step = reduced_system(prob, z, data, da, dl, jac)
    for it in range(iterations):
        accepted = False
        for _ in range(LM_TRIES):
            step = bounded_step(prob, z, H, g, mu)
            dn = nuisance_step(step, mu)
            z_held = z.copy()
            z_held[: k + 3] += step
            z_new = z_held.copy()
            z_new[k + 3 : k + 3 + n] += dn[:, 0]
            z_new[k + 3 + n :] += dn[:, 1]
            # Near the fit, each record's better of its nuisances' linearised optimum and its
            # nuisances as they were, then a Gauss–Newton polish, are as good as a grid and
            # cost 9 shots a record; only a record whose cost jumped (it crossed an outcome's
            # edge) has its shot searched again by the grids.
            z_best, evaluated = best_of(prob, [z_new, z_held])
            z_new, new = polish(prob, z_best, TRIAL_POLISH, evaluated)
            jumped = np.flatnonzero(prob.record_costs(z_new, new[0]) - prob.record_costs(
                z, data) > JUMP_COST)  # fmt: skip
            if len(jumped):
                # Only those records' shots are searched and polished again: the others'
                # evaluation holds.
                z_new = refine(prob, z_new, ZOOM, only=jumped)
                new = merged(new, evaluate(prob, z_new, jumped), jumped)
                z_new, new = polish(prob, z_new, evaluated=new, only=jumped)
            new_cost = prob.cost(z_new, new[0])
            if new_cost < cost:
                z, (data, da, dl, keys), cost = z_new, new, new_cost
                mu = max(mu / 3, 1e-6)
                accepted = True
                break
            mu *= 5
        if not accepted:
            break
        norm = np.sqrt((data**2).sum(1))
        prob.say(f"    iteration {it + 1} (damping {mu:.2g}): objective {cost:.1f}, record "
                 f"residual median {1e3 * np.median(norm):.1f} mm, constants "
                 + " ".join(f"{v:.4g}" for v in prob.values(z[:k])))  # fmt: skip
        jac = constant_jacobian(prob, z, data, keys)
        H, g, nuisance_step = reduced_system(prob, z, data, da, dl, jac)
    return z, data, jac, H


def fit(records: list[ShotRecord], params: Params | None = None, say=None,
        rounds=ROUNDS, seed: int = 0, search: bool = False, stop=None) -> FitResult:  # fmt: skip
    """Fit the constants of ``params``' collision model (physics.calibrate.constants), the
    power speeds and the noise to ``records`` from ``params`` (``search=True``: first the
    global search, for a start that may be far, at many times the cost; ``stop() → True``
    abandons the fit at its next batch, a ``BadInput``)."""
    t0 = time.perf_counter()
    params = params or Params()
    say = say or (lambda *a: None)
    check_enough(records)
    obs = prepare(records)
    prob = Problem(obs, params, available(params), say)
    if stop is not None:
        prob.stop = stop
    u0 = np.zeros(prob.k)
    if search:
        say(f"  global search: {len(SEARCH_STEPS)} sweeps over {prob.k} constants")
        prob.sig_pos = SEARCH_SIGMA_POS
        u0 = global_search(prob, np.random.default_rng(seed))
        prob.sig_pos = START_SIGMA_POS
    say(f"  start: a grid of up to {(len(SCAN_ANGLES) + len(SCAN_IMPLIED)) * len(SCAN_SPEEDS)} "
        f"shots for each of {len(obs)} records")  # fmt: skip
    delta, logv = scan(prob, u0)
    z = np.concatenate([u0, prob.power_logs(logv), delta, logv])
    for r, iterations in enumerate(rounds):
        # From the bounded rounds on (the constants near), every record's shot is also looked
        # for over the noise model's whole range (search.rescan), not only round its basin.
        shots = prob.shots
        z = polish(prob, rescan(prob, z) if r >= BOUNDED_FROM else
                   refine(prob, z, ZOOM if r == 0 else ZOOM[1:]))[0]  # fmt: skip
        searched = prob.shots - shots
        if r == 0:  # the power speeds from the refined shots, not the coarse grid's
            z[prob.k : prob.k + 3] = prob.power_logs(prob.split(z)[3])
        u, _, delta, logv = prob.split(z)
        if r >= BOUNDED_FROM:
            prob.bounded = True
        prob.table_noise(prob.params_at(u), delta, logv)
        say(f"  round {r + 1}: σ_aim {math.degrees(prob.sig_a):.3f}°, σ_speed "
            f"{100 * prob.sig_v:.2f} %, σ_pos {1e3 * prob.sig_pos:.1f} mm, "
            f"{int(prob.active.sum())} constants; every record's shot searched: {searched} "
            "shots")  # fmt: skip
        z, data, jac, A = solve(prob, z, iterations)
        # The aim and speed spreads stay the noise model's until the constants are fitted:
        # estimated from offsets a wrong model inflates, they would widen the priors that tie
        # each record's shot to its power's speed, and so hide the constants (a cushion's
        # restitution is paid for by a shot's speed) and keep the model wrong.
        prob.update_sigmas(z, data, noise=r == len(rounds) - 1)
        if r == 0:
            drop_unobserved(prob, A)
            z[: prob.k] *= prob.active
        if r == len(rounds) - 2:
            z = profile_step(prob, z, A)
    # The final curvature with the final σ's, its derivatives consistent along the scale
    # direction (physics.calibrate.jacobian.scale_consistent).
    data, da, dl, keys = evaluate(prob, z)
    jac = constant_jacobian(prob, z, data, keys, dl)
    A, _, nuisance_step = reduced_system(prob, z, data, da, dl, jac)
    sd = np.maximum(sigmas(A), sandwich_sigmas(A, prob.grads))
    # Which figures these records observe to the target precision (physics.calibrate.observe).
    say(f"  observed to ±{100 * TARGET_REL:.0f} %? (95 %: the curvature, then the profile)")
    shots = prob.shots
    precise = to_target(prob, z, sd, TARGET_REL, JUMP_COST, (A, nuisance_step))
    say(f"    ({prob.shots - shots} shots)")
    return build_result(prob, z, data, jac, sd, records, params, t0, precise)


def profile_step(prob: Problem, z, A):
    """Before the last round: the ``PROFILE_CONSTANTS`` constants known worst (relative to their
    value) each tried ``PROFILE_STEP`` up and down with every record's shot searched again by the
    zoom grids, the best kept (the last round then refines from it).

    The curvature sees each record's aim and speed in their current basin only; where a
    constant changes which basin a record's shot is best in, its objective profile is flatter
    than the curvature says and a Levenberg–Marquardt step does not cross it. The throw's ``b``
    and the spinning friction are such: on seed 1 of the bench, with the shots searched again,
    the objective is flat within about 8 over ±8 % of ``b`` (442–445, its fitted −10.6 % not the
    lowest) where the shots only polished rise 20."""
    k = prob.k
    vals = prob.values(z[:k])
    rel = sigmas(A)[:k] * prob.ps / np.maximum(np.abs(vals), 1e-12)
    rel[~prob.active] = -1.0

    def searched(zz):
        zz, ev = polish(prob, refine(prob, zz, ZOOM[1:]))
        return zz, prob.cost(zz, ev[0])

    best_z, best = searched(z)
    for j in np.argsort(-rel)[:PROFILE_CONSTANTS]:
        if rel[j] < 0:
            continue
        centre = best_z.copy()
        for sign in (-1.0, 1.0):
            trial = centre.copy()
            target = prob.values(centre[:k])[j] * (1 + sign * PROFILE_STEP)
            trial[j] = np.clip((target - prob.c0[j]) / prob.ps[j], prob.lo[j], prob.hi[j])
            trial, cost = searched(trial)
            if cost < best:
                prob.say(f"    profile: {prob.consts[j].path} {prob.values(trial[:k])[j]:.4g} "
                         f"(objective {cost:.1f}, was {best:.1f})")  # fmt: skip
                best_z, best = trial, cost
    return best_z


def drop_unobserved(prob: Problem, A) -> None:
    """Leave out, one at a time, the constant known worst while its uncertainty (given the ones
    already left out) is above ``OBSERVED`` prior σ: of a degenerate pair, one is kept."""
    while prob.active.any():
        keep = np.concatenate([prob.active, np.ones(len(A) - prob.k, bool)])
        sd = np.full(prob.k, -1.0)
        sd[prob.active] = sigmas(A[np.ix_(keep, keep)])[: int(prob.active.sum())]
        j = int(np.argmax(sd))
        if sd[j] <= OBSERVED:
            return
        prob.say(f"    {prob.consts[j].path}: ±{sd[j]:.2f} prior σ, unobserved: kept")
        prob.active[j] = False


def check_enough(records) -> None:
    n = len(records)
    if n < MIN_RECORDS:
        raise BadInput(
            f"only {n} usable shot record(s); a fit needs at least {MIN_RECORDS}",
            hint=f"record ≥ {MIN_RECORDS - n} more shots (the robot's own shots of every power, "
            "some that hit a ball and some that rebound off a cushion), then calibrate again",
        )
