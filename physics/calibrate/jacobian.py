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


def constant_jacobian(prob: Problem, z, data, keys) -> np.ndarray:
    """(N, 4, k) derivative of the data residuals by each active constant (in prior σ): every
    record × every active constant nudged, one batch."""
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
    runs = prob.run(plist, lambda i: np.full(m, prob.obs[i].angle + delta[i]),
                    lambda i: np.full(m, math.exp(logv[i])),
                    lambda i: np.arange(m))  # fmt: skip
    # prior σ over value: a slope per prior σ times this is one per relative change
    per_rel = np.abs(prob.values(u)) / prob.ps
    for i, (res, k2) in enumerate(runs):
        for c, j in enumerate(active):
            slope = (res[c] - data[i]) / steps[c]
            moved = (np.hypot(*slope[:2]) + np.hypot(*slope[2:])) * per_rel[j]
            if k2[c] == keys[i] and moved < CHAOTIC:
                jac[i, :, j] = slope
    return jac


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
