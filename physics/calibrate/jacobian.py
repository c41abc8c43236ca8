"""Derivatives of the residuals and the reduced Gauss–Newton system.

Every derivative is a finite difference from batch simulation (new parameters never
recompile): :func:`evaluate` runs every record's shot with its aim and its speed nudged (the
nuisance derivatives), :func:`constant_jacobian` every record's shot under each active constant
nudged — each one batch of all records × all nudges. A derivative whose nudge changes the
outcome (another first contact, a ball dropped or not), or moves a rest point by more than
``CHAOTIC`` per relative change of the constant (a chaotic path), is taken as zero. The power
speeds enter only the priors, so their columns are exact.

:func:`reduced_system` projects every record's two nuisances out (variable projection): the
outer step is in the constants and the three power speeds only, the nuisances follow by their
linearised optimum. Its matrix, inverted, is the constants' uncertainty marginal over the
nuisances.
"""

from __future__ import annotations

import math

import numpy as np

from physics.calibrate.constants import POWERS
from physics.calibrate.problem import Problem

H_ANGLE = 2e-4  # rad: aim nudge of the finite differences
H_LOG_SPEED = 1e-3  # log-speed nudge
H_PRIOR = 0.05  # constant nudge, in prior σ
# A record whose rest points move more than this (m) per unit relative change of a constant
# (d/d ln c) is chaotic in it (a path of many cushions and contacts: the nudge moved it by
# decimetres); its derivative is no slope a step can follow, so it is taken as zero, like an
# outcome change. A smooth path moves at most about its length (a rest distance goes as 1/μ_r):
# so per relative change, not per prior σ, which would drop the long rolls that tell μ_r best.
CHAOTIC = 8.0
# The constants that scale with the square of every speed (:func:`scale_consistent`), rolling
# friction first (its column is the one made consistent), and the scale direction's nudge.
SCALE = ("physics.rolling_friction", "physics.sliding_friction", "physics.spinning_friction")
H_SCALE = 5e-3  # relative speed nudge of the scale direction (the frictions 2 × this)


def evaluate(prob: Problem, z, records=None):
    """Residuals and their nuisance derivatives at ``z``: data (N, 4) m, d/dδ (N, 4),
    d/dlogv (N, 4), outcome keys (N,) — of every record, or of those of ``records`` (in
    that order)."""
    u, _, delta, logv = prob.split(z)
    runs = prob.run(prob.params_at(u),
                    lambda i: prob.obs[i].angle + delta[i] + np.array([0.0, H_ANGLE, 0.0]),
                    lambda i: np.exp(logv[i] + np.array([0.0, 0.0, H_LOG_SPEED])),
                    records=records)  # fmt: skip
    data = np.array([r[0][0] for r in runs])
    keys = [r[1][0] for r in runs]
    da = np.array([(r[0][1] - r[0][0]) / H_ANGLE if r[1][1] == r[1][0] else np.zeros(4)
                   for r in runs])  # fmt: skip
    dl = np.array([(r[0][2] - r[0][0]) / H_LOG_SPEED if r[1][2] == r[1][0] else np.zeros(4)
                   for r in runs])  # fmt: skip
    return data, da, dl, keys


def constant_jacobian(prob: Problem, z, data, keys, dl=None) -> np.ndarray:
    """(N, 4, k) derivative of the data residuals by each active constant (in prior σ): every
    record × every active constant nudged, one batch (with ``dl``, the data's log-speed
    derivative, the scale direction too, and the columns made consistent with it:
    :func:`scale_consistent`)."""
    u, _, delta, logv = prob.split(z)
    jac = np.zeros((prob.n, 4, prob.k))
    active = np.flatnonzero(prob.active)
    if not len(active):
        return jac
    steps, plist = [], []
    for j in active:
        uj = u.copy()
        step = H_PRIOR if uj[j] + H_PRIOR <= prob.hi[j] else -H_PRIOR
        uj[j] += step
        steps.append(step)
        plist.append(prob.params_at(uj))
    m = len(active)
    scale = _scale_members(prob) if dl is not None else None
    speed_step = np.zeros(m)
    if scale is not None:
        # One more set: the scale direction (every scale friction × (1 + 2ε), each record's
        # speed × (1 + ε)), which leaves a path nearly unchanged.
        us = u.copy()
        us[scale] += 2 * H_SCALE * prob.values(u)[scale] / prob.ps[scale]
        plist.append(prob.params_at(us))
        speed_step = np.append(speed_step, H_SCALE)
    sets = len(plist)
    runs = prob.run(plist, lambda i: np.full(sets, prob.obs[i].angle + delta[i]),
                    lambda i: np.exp(logv[i] + speed_step),
                    lambda i: np.arange(sets))  # fmt: skip
    # prior σ over value: a slope per prior σ times this is one per relative change
    per_rel = np.abs(prob.values(u)) / prob.ps
    along = np.zeros((prob.n, 4))
    for i, (res, k2) in enumerate(runs):
        for c, j in enumerate(active):
            slope = (res[c] - data[i]) / steps[c]
            moved = (np.hypot(*slope[:2]) + np.hypot(*slope[2:])) * per_rel[j]
            if k2[c] == keys[i] and moved < CHAOTIC:
                jac[i, :, j] = slope
        if scale is not None and k2[m] == keys[i]:
            slope = (res[m] - data[i]) / H_SCALE
            if np.hypot(*slope[:2]) + np.hypot(*slope[2:]) < CHAOTIC:
                along[i] = slope
    if scale is not None:
        scale_consistent(prob, u, jac, along, dl, scale)
    return jac


def _scale_members(prob: Problem):
    """Indices of the active constants of :data:`SCALE`, rolling friction first; None when
    rolling friction is not fitted (nothing ties the scale then but the power speeds)."""
    paths = [c.path for c in prob.consts]
    if SCALE[0] not in paths or not prob.active[paths.index(SCALE[0])]:
        return None
    return np.array([paths.index(p) for p in SCALE if p in paths and prob.active[paths.index(p)]])


def scale_consistent(prob: Problem, u, jac, along, dl, scale) -> None:
    """Make every record's derivatives agree with its measured one along the scale direction.

    Scaling every launch speed by ``1 + ε`` and the sliding, rolling and spinning frictions by
    ``1 + 2ε`` runs every ball along nearly the same path, only faster (what changes is the
    weak speed terms: the throw curve's ``e^(−c·v)``, the pockets' sink speed). The finite
    differences of the single constants and of the speed are each zeroed where a nudge changes
    the outcome or the path is chaotic; a record whose rolling friction slope is zeroed but
    whose speed slope is not then tells the linearised fit that the scale direction moves its
    data, which it hardly does, and the curvature reports the scale as known far better than it
    is (seed 0 of the bench: μ_r ±0.4 % and 5 % off). So the rolling friction column is taken
    from the scale direction's own derivative ``along`` (per ε: Σ over the scale frictions of
    ``2 · slope · value / prior σ``, plus the log-speed slope), measured directly (zero where
    that nudge changes the outcome or is chaotic itself). Used for the fit's uncertainties, not
    its steps: with it in every step the rounds annealed σ_pos more slowly (5.6 mm against
    1.5 mm after six rounds) and ended further off."""
    r = scale[0]
    per_rel = 2 * prob.values(u) / prob.ps
    rest = along - dl - sum(jac[:, :, j] * per_rel[j] for j in scale[1:])
    jac[:, :, r] = rest / per_rel[r]


def record_system(prob: Problem, i, z, data, da, dl, jac, w):
    """Record ``i``'s residuals (6,), nuisance Jacobian (6, 2) and outer Jacobian (6, k+3)
    (outer: the constants, in prior σ, and the three log power speeds)."""
    k = prob.k
    _, lam, delta, logv = prob.split(z)
    sw = math.sqrt(w[i]) / prob.sig_pos
    centre = prob.centres(lam)[i]
    prior = [delta[i] / prob.sig_a, (logv[i] - centre) / prob.sig_l[i]]
    r = np.concatenate([data[i] * sw, prior])
    jn = np.zeros((6, 2))
    jn[:4, 0], jn[:4, 1] = da[i] * sw, dl[i] * sw
    jn[4, 0], jn[5, 1] = 1.0 / prob.sig_a, 1.0 / prob.sig_l[i]
    jo = np.zeros((6, k + 3))
    jo[:4, :k] = jac[i] * sw
    if np.isnan(prob.anchor[i]):
        jo[5, k + prob.power_of[i] - 1] = -1.0 / prob.sig_v
    return r, jn, jo


def reduced_system(prob: Problem, z, data, da, dl, jac):
    """Gauss–Newton matrix and gradient of the outer unknowns with every record's nuisances
    projected out, and the nuisance update each outer step implies."""
    k = prob.k
    w = prob.residuals(z, data)[0]
    H = np.zeros((k + 3, k + 3))
    g = np.zeros(k + 3)
    parts = []
    for i in range(prob.n):
        r, jn, jo = record_system(prob, i, z, data, da, dl, jac, w)
        m_inv = np.linalg.inv(jn.T @ jn)
        proj = np.eye(6) - jn @ m_inv @ jn.T
        pj, pr = proj @ jo, proj @ r
        H += pj.T @ pj
        g += pj.T @ pr
        prob.grads[i] = pj.T @ pr
        parts.append((r, jn, jo))
        prob.post_var[i] = m_inv[0, 0], m_inv[1, 1]
    u = prob.split(z)[0]
    H[:k, :k] += np.diag(prob.active.astype(float))
    g[:k] += u * prob.active
    for j in np.flatnonzero(~prob.active):
        H[j, j] += 1.0
    has_power = np.isnan(prob.anchor)
    for p in POWERS:
        if not (prob.power_of[has_power] == p).any():
            H[k + p - 1, k + p - 1] += 1.0

    def nuisance_step(step, mu):
        """The nuisances' damped Gauss–Newton step given the outer ``step``."""
        out = np.zeros((prob.n, 2))
        for i, (r, jn, jo) in enumerate(parts):
            m = jn.T @ jn
            out[i] = -np.linalg.solve(m + mu * np.diag(np.diag(m)), jn.T @ (r + jo @ step))
        return out

    return H, g, nuisance_step
