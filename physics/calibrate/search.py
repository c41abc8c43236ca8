"""Finding the basin and each record's shot: the global search of the constants and the grids
of every record's aim and speed.

- :func:`global_search`: on ``SEARCH_RECORDS`` records, each constant in turn over a few values
  round the best so far (sweeps of ``SEARCH_STEPS`` prior σ; the values of one constant are
  simulated together, one batch), scored by a cheap profile objective: each record's aim and
  speed the best of a grid, each power's speed the best for its records (``SEARCH_SIGMA_POS``).
- :func:`scan`: every record's start aim offset and log speed, the best of a grid of aim offsets
  (the noise model's, and round the aim the first object ball's path implies) × speeds.
- :func:`refine`: every record's aim and speed improved by grids shrinking round the current
  ones (``ZOOM``), the current point the grid's centre, so a stage never makes a record worse;
  :func:`rescan`: first a wide grid over the noise model's range (``WIDE``), for another basin.

Each is one batch of every record's shots a step (physics.calibrate.batch).
"""

from __future__ import annotations

import math

import numpy as np

from physics.calibrate.constants import POWERS
from physics.calibrate.features import implied_aim, nominal_speed
from physics.calibrate.problem import Problem

SCAN_ANGLES = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])  # start grid of aim offsets, × σ_θ
SCAN_SPEEDS = np.exp(np.linspace(-0.3, 0.3, 6))  # start grid of speed factors
SCAN_IMPLIED = np.radians([-0.05, -0.02, 0.0, 0.02, 0.05])  # round the implied aim, rad
# Zoom grids of each record's aim and speed: (half-width in σ_θ, half-width in log speed).
ZOOM = ((0.4, 0.06), (0.1, 0.015), (0.025, 0.004))
ZOOM_POINTS = (5, 7)  # aim × speed points of a zoom grid
# The wide grid of each record's shot (:func:`rescan`): ± this many σ_θ and σ_v round the aim
# sent and its power's speed (the noise model's range), these points each way. A record's cost
# over its aim and speed has many basins (every contact and cushion a path meets is an edge),
# and the zoom grids only look round the one a record's shot is in: at the true constants, with
# every record's shot searched from where the fit had left it, 18 of seed 1's 100 records were
# more than 1 worse than from their executed shots (20 in all, speeds 3–6 % off), and the one
# power 3 record that told its speed best sat 6.9 % below it, pulling the power's speed.
WIDE = (2.5, 2.5)
WIDE_POINTS = (9, 9)
SEARCH_SIGMA_POS = 0.05  # m: position scale of the global search
SEARCH_RECORDS = 16  # records the global search uses
SEARCH_STEPS = (1.0, 0.5, 0.25)  # its sweeps' steps, in prior σ
SEARCH_MULTIPLES = (-2, -1, 1, 2)  # values tried round the best, in steps
SEARCH_SPEEDS, SEARCH_SPEED_SPAN = 15, 0.3  # its speed grid: points over ± this log speed
SEARCH_IMPLIED = np.radians([-0.03, 0.0, 0.03])  # its aim offsets round the implied aim


def scan(prob: Problem, u) -> tuple[np.ndarray, np.ndarray]:
    """Start values of every record's aim offset and log speed under constants ``u``."""
    params = prob.params_at(u)
    nominal = [math.log(nominal_speed(o, params)) for o in prob.obs]
    speeds = np.log(SCAN_SPEEDS)
    offsets = []
    for o in prob.obs:
        da = list(SCAN_ANGLES * prob.sig_a)
        implied = implied_aim(o, params)
        if implied is not None:
            da += list(implied + SCAN_IMPLIED)
        offsets.append(np.array(da))
    runs = prob.run(params, lambda i: prob.obs[i].angle + np.repeat(offsets[i], len(speeds)),
                    lambda i: np.exp(nominal[i] + np.tile(speeds, len(offsets[i]))))
    delta, logv = np.zeros(prob.n), np.zeros(prob.n)
    for i, (res, _) in enumerate(runs):
        grid_a = np.repeat(offsets[i], len(speeds))
        grid_l = np.tile(speeds, len(offsets[i]))
        sq = (res**2).sum(1) / prob.sig_pos**2
        cost = prob.rho(sq)[0] + (grid_a / prob.sig_a) ** 2
        j = int(np.argmin(cost))
        delta[i], logv[i] = grid_a[j], nominal[i] + grid_l[j]
    return delta, logv


def rescan(prob: Problem, z) -> np.ndarray:
    """``z`` with every record's aim offset and log speed the best of its current ones and the
    wide grid (:data:`WIDE`: the noise model's range, round the aim sent and the speed its
    power's or its known one), then the zoom grids round it (from the widest for a record that
    moved, from the second for one that kept its shot)."""
    z = z.copy()
    k, n = prob.k, prob.n
    u, lam, _, _ = prob.split(z)
    centre = prob.centres(lam)
    delta = z[k + 3 : k + 3 + n]  # views: updated in place
    logv = z[k + 3 + n :]
    ga = np.linspace(-1.0, 1.0, WIDE_POINTS[0]) * WIDE[0] * prob.sig_a
    gl = np.linspace(-1.0, 1.0, WIDE_POINTS[1]) * WIDE[1]
    ga, gl = np.repeat(ga, len(gl)), np.tile(gl, len(ga))
    # Each record's grid, its current shot last (so a record never gets worse).
    a_of = [np.append(ga, delta[i]) for i in range(n)]
    l_of = [np.append(centre[i] + gl * prob.sig_l[i], logv[i]) for i in range(n)]
    runs = prob.run(prob.params_at(u), lambda i: prob.obs[i].angle + a_of[i],
                    lambda i: np.exp(l_of[i]))  # fmt: skip
    moved = []
    for i, (res, _) in enumerate(runs):
        sq = (res**2).sum(1) / prob.sig_pos**2
        cost = (prob.rho(sq)[0] + (a_of[i] / prob.sig_a) ** 2
                + ((l_of[i] - centre[i]) / prob.sig_l[i]) ** 2)  # fmt: skip
        j = int(np.argmin(cost))
        if j < len(ga):
            moved.append(i)
        delta[i], logv[i] = a_of[i][j], l_of[i][j]
    # A record that moved to a grid point is searched round it from the widest zoom grid on; the
    # others as every round's search does, from the second.
    if moved:
        z = refine(prob, z, ZOOM[:1], only=moved)
    return refine(prob, z, ZOOM[1:])


def refine(prob: Problem, z, stages=ZOOM, only=None) -> np.ndarray:
    """``z`` with every record's (or the records ``only``'s) aim offset and log speed improved
    by the zoom grids ``stages``, under the current constants, speeds and σ's."""
    z = z.copy()
    k, n = prob.k, prob.n
    u, lam, _, _ = prob.split(z)
    params = prob.params_at(u)
    centre = prob.centres(lam)
    idx = np.arange(n) if only is None else np.asarray(only, int)
    delta = z[k + 3 : k + 3 + n]  # views: updated in place
    logv = z[k + 3 + n :]
    for half_a, half_l in stages:
        ga = np.linspace(-1.0, 1.0, ZOOM_POINTS[0]) * half_a * prob.sig_a
        gl = np.linspace(-1.0, 1.0, ZOOM_POINTS[1]) * half_l
        ga, gl = np.repeat(ga, len(gl)), np.tile(gl, len(ga))
        runs = prob.run(params, lambda i, ga=ga: prob.obs[i].angle + delta[i] + ga,
                        lambda i, gl=gl: np.exp(logv[i] + gl), records=idx)  # fmt: skip
        for i, (res, _) in zip(idx, runs, strict=True):
            sq = (res**2).sum(1) / prob.sig_pos**2
            cost = (prob.rho(sq)[0] + ((delta[i] + ga) / prob.sig_a) ** 2
                    + ((logv[i] + gl - centre[i]) / prob.sig_l[i]) ** 2)  # fmt: skip
            j = int(np.argmin(cost))
            delta[i] += ga[j]
            logv[i] += gl[j]
    return z


def profile_costs(prob: Problem, us: list, idx) -> list[float]:
    """The global search's objective of each constants vector of ``us`` on records ``idx``,
    all simulated in one batch."""
    plist = [prob.params_at(u) for u in us]
    grid_l = np.linspace(-SEARCH_SPEED_SPAN, SEARCH_SPEED_SPAN, SEARCH_SPEEDS)
    lam0 = np.log(np.array(prob.start.powers.speeds, float))
    grids = {}
    for i in idx:
        o = prob.obs[i]
        implied = implied_aim(o, prob.start)
        if implied is None:
            da = np.array([-1.0, 0.0, 1.0, 2.0]) * prob.sig_a
        else:
            da = np.concatenate([[0.0], implied + SEARCH_IMPLIED])
        base = o.log_anchor if o.log_anchor is not None else lam0[o.power - 1]
        grids[i] = (np.repeat(da, len(grid_l)), base + np.tile(grid_l, len(da)), base, len(da))
    m = len(plist)
    runs = prob.run(plist, lambda i: np.tile(prob.obs[i].angle + grids[i][0], m),
                    lambda i: np.tile(np.exp(grids[i][1]), m),
                    lambda i: np.repeat(np.arange(m), len(grids[i][0])), records=idx)  # fmt: skip
    out = []
    for c, u in enumerate(us):
        profiles = {}
        for i, (res, _) in zip(idx, runs, strict=True):
            a, _, base, n_a = grids[i]
            sq = (res[c * len(a) : (c + 1) * len(a)] ** 2).sum(1) / prob.sig_pos**2
            cost = prob.rho(sq)[0] + (a / prob.sig_a) ** 2
            profiles[i] = (base + grid_l, cost.reshape(n_a, len(grid_l)).min(0))
        out.append(_profile_total(prob, u, idx, profiles, lam0))
    return out


def _profile_total(prob: Problem, u, idx, profiles, lam0) -> float:
    """The prior of ``u`` plus each record's profile, a power's speed the best for its records."""
    total = float((np.clip(u, prob.lo, prob.hi) ** 2).sum())
    fine = np.linspace(-SEARCH_SPEED_SPAN, SEARCH_SPEED_SPAN, 4 * SEARCH_SPEEDS)
    for p in (0, *POWERS):
        members = [i for i in idx if (prob.obs[i].power or 0) == p and
                   (p == 0) == (prob.obs[i].log_anchor is not None)]  # fmt: skip
        if not members:
            continue
        if p == 0:  # known speeds: the prior is centred on each record's own
            for i in members:
                ls, c = profiles[i]
                total += float((c + ((ls - prob.anchor[i]) / prob.sig_l[i]) ** 2).min())
            continue
        options = lam0[p - 1] + fine
        per = np.zeros(len(options))
        for i in members:
            ls, c = profiles[i]
            per += (c[None, :] + ((ls[None, :] - options[:, None]) / prob.sig_v) ** 2).min(1)
        total += float(per.min())
    return total


def global_search(prob: Problem, rng) -> np.ndarray:
    """Coordinate search of the constants (in prior σ) on a subset of the records: each in turn
    over a few values round the best so far, the others held, in sweeps of shrinking steps; the
    least-squares rounds then start in the right basin."""
    idx = np.sort(rng.permutation(prob.n)[:SEARCH_RECORDS])
    best_u = np.zeros(prob.k)
    best = profile_costs(prob, [best_u], idx)[0]
    for sweep, step in enumerate(SEARCH_STEPS):
        for j in range(prob.k):
            trials = []
            for m in SEARCH_MULTIPLES:
                u = best_u.copy()
                u[j] = np.clip(u[j] + m * step, prob.lo[j], prob.hi[j])
                if u[j] != best_u[j]:
                    trials.append(u)
            if not trials:
                continue
            costs = profile_costs(prob, trials, idx)
            c = int(np.argmin(costs))
            if costs[c] < best:
                best, best_u = costs[c], trials[c]
        prob.say(f"    sweep {sweep + 1}: objective {best:.1f} ({len(idx)} records), constants "
                 + " ".join(f"{v:.4g}" for v in prob.values(best_u)))  # fmt: skip
    return best_u
