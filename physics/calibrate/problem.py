"""The fit's unknowns and objective: errors-in-variables least squares with a robust loss.

Unknowns ``z = [u (constants, in prior σ from the start), log v_p (3 power speeds), δ_i (N aim
errors), log v_i (N launch speeds)]``. Each record's shot was executed with its own unknown aim
error ``δ_i`` and launch speed ``v_i``, with the noise model as their prior (``δ_i ~ N(0, σ_θ)``,
``log v_i ~ N(log v_p, σ_v)`` for power ``p``, or ``N(log speed, KNOWN_SPEED_REL)`` round a
record's known ``"speed"``); the constants have Gaussian priors (``Constant.prior_sigma``).
Each feature residual (physics.calibrate.features) is divided by the position scale ``σ_pos``
and a record's squared residual goes through a Cauchy loss (``c = CAUCHY``), so a record the
model cannot explain (a shot that kissed a third ball) weighs little; in the fit's later rounds
a bounded one (Geman–McClure, :func:`robust`), so that such a record adds at most ``c²``.
Between rounds ``σ_θ``, ``σ_v`` (EM: the fitted offsets' spread plus their own variance) and
``σ_pos`` (the residuals' robust spread) are estimated again.

:meth:`Problem.run` simulates any shots of every record under any number of parameter sets in
one batch (physics.calibrate.batch).
"""

from __future__ import annotations

import math

import numpy as np

from physics.calibrate.batch import TABLE_BUCKETS, simulate_many
from physics.calibrate.constants import POWERS, Constant, value, with_constants
from physics.calibrate.features import Observed, features, table_pockets
from physics.errors import BadInput
from physics.params import Params

KNOWN_SPEED_REL = 0.01  # σ of a record's known launch speed ("speed"), relative
CAUCHY = 3.0  # Cauchy loss scale, in σ_pos (a record's residual norm)
START_SIGMA_POS = 0.02  # m: position scale of the first round (wide: far records still pull)
MIN_SIGMA = (math.radians(0.005), 0.001, 0.0005)  # floors of σ_θ (rad), σ_v, σ_pos (m)
TABLE_NOISE_STEP = 1.0  # secant of the data by a ball's seen centre, over this × noise.position


def robust(sq, bounded: bool = False):
    """``(ρ, ρ')`` of squared residual norms ``sq`` (in σ_pos²): Cauchy, ``c² ln(1 + s/c²)``,
    or with ``bounded`` Geman–McClure, ``c² s / (c² + s)``, whose cost stops at ``c²``."""
    c2 = CAUCHY**2
    if bounded:
        return c2 * sq / (c2 + sq), (c2 / (c2 + sq)) ** 2
    return c2 * np.log1p(sq / c2), 1.0 / (1.0 + sq / c2)


class Problem:
    """The records, the constants fitted, the priors and σ's, and the objective's parts."""

    def __init__(self, obs: list[Observed], start: Params, consts: list[Constant], say):
        self.obs, self.start, self.say = obs, start, say
        self.consts = consts
        self.active = np.ones(len(consts), bool)
        self.pockets = table_pockets(start)
        self.n = len(obs)
        self.k = len(consts)
        self.c0 = np.array([value(start, c.path) for c in consts])
        self.ps = np.array([c.prior_sigma for c in consts])
        self.lo = (np.array([c.lo for c in consts]) - self.c0) / self.ps
        self.hi = (np.array([c.hi for c in consts]) - self.c0) / self.ps
        self.sig_a = max(math.radians(start.noise.angle_deg), MIN_SIGMA[0])
        self.sig_v = max(start.noise.speed_rel, MIN_SIGMA[1])
        self.sig_pos = START_SIGMA_POS
        self.bounded = False  # the loss: Cauchy, or Geman–McClure (see robust)
        self.power_of = np.array([o.power or 0 for o in obs])
        self.anchor = np.array([np.nan if o.log_anchor is None else o.log_anchor for o in obs])
        self.tables = np.stack([o.rec.before for o in obs])
        self.shots = 0
        self.calls = 0
        self.stop = lambda: False  # → True: the fit is abandoned at the next batch
        self.whiten = np.broadcast_to(np.eye(4), (self.n, 4, 4)).copy()  # see table_noise
        self.post_var = np.zeros((self.n, 2))  # each record's nuisance variances (δ, log v)
        self.grads = np.zeros((self.n, self.k + 3))  # each record's share of the gradient

    def split(self, z):
        k, n = self.k, self.n
        return z[:k], z[k : k + 3], z[k + 3 : k + 3 + n], z[k + 3 + n :]

    def values(self, u) -> np.ndarray:
        """The constants' values at ``u`` (in prior σ from the start, clipped to the bounds)."""
        return self.c0 + self.ps * np.clip(u, self.lo, self.hi)

    @property
    def sig_l(self) -> np.ndarray:
        """(N,) σ of each record's log-speed prior: the robot's speed σ around its power's
        speed, or ``KNOWN_SPEED_REL`` around a known one."""
        return np.where(np.isnan(self.anchor), self.sig_v, KNOWN_SPEED_REL)

    def params_at(self, u) -> Params:
        return with_constants(self.start, {c.path: v for c, v in zip(self.consts,
                                                                     self.values(u), strict=True)})

    def run(self, params, angles_of, speeds_of, sets_of=None, records=None) -> list:
        """Per record (every one, or those of ``records``), the residuals (S, 4) and outcome
        keys of its shots ``angles_of(i)``, ``speeds_of(i)``, under ``params`` (one ``Params``,
        or a list with ``sets_of(i)`` the set of each shot): all in one batch."""
        if self.stop():
            raise BadInput("the fit was stopped", hint="calibrate again", code="stopped")
        plist = params if isinstance(params, list) else [params]
        records = range(self.n) if records is None else list(records)
        out = []
        chunk = TABLE_BUCKETS[-1]
        for start in range(0, len(records), chunk):
            part = list(records)[start : start + chunk]
            a = [np.atleast_1d(np.asarray(angles_of(i), float)) for i in part]
            v = [np.atleast_1d(np.asarray(speeds_of(i), float)) for i in part]
            s = [np.zeros(len(x), int) if sets_of is None else np.asarray(sets_of(i), int)
                 for i, x in zip(part, a, strict=True)]  # fmt: skip
            table_of = np.concatenate([np.full(len(x), j) for j, x in enumerate(a)])
            sims = simulate_many(self.tables[part], plist, table_of, np.concatenate(s),
                                 np.concatenate(a), np.concatenate(v))  # fmt: skip
            self.shots += len(table_of)
            self.calls += 1
            at = 0
            for j, i in enumerate(part):
                m = len(a[j])
                sl = slice(at, at + m)
                res, keys = features(sims.final[sl], sims.pocket[sl], sims.first_contact[sl],
                                     self.obs[i], self.pockets)  # fmt: skip
                out.append((res @ self.whiten[i].T, keys))
                at += m
        return out

    def table_noise(self, params, delta, logv) -> None:
        """Weigh each record by how much the table-state noise alone moves its data.

        The photo before the shot places every ball with σ ``noise.position``; the simulation
        starts from those seen centres, so a record whose outcome is sensitive to them (a thin
        cut, a path of many cushions, a ball near a pocket's edge) scatters though the constants
        are right, and a fit that does not know it bends the constants to shrink that scatter
        (a bias: a deader cushion shortens every path). Each record's data covariance is taken
        as ``σ² (I + J Jᵀ)``, ``J`` the secant of its four data by every object ball's seen
        centre over one σ (``TABLE_NOISE_STEP``; the cue ball's own error is its shot's aim and
        speed, fitted already), and the data are whitened by ``(I + J Jᵀ)^(−1/2)``: in m still,
        a record the noise cannot move keeps its weight. Two shots a ball a record, one batch."""
        h = self.start.noise.position * TABLE_NOISE_STEP
        self.whiten[:] = np.eye(4)
        if h <= 0:
            return
        tables, owner = [], []
        for i, o in enumerate(self.obs):
            before = o.rec.before
            for b in np.flatnonzero(~np.isnan(before[1:, 0])) + 1:
                for axis in (0, 1):
                    t = before.copy()
                    t[b, axis] += h
                    tables.append(t)
                    owner.append(i)
            tables.append(before.copy())
            owner.append(i)
        owner = np.array(owner)
        angles = np.array([self.obs[i].angle for i in owner]) + delta[owner]
        speeds = np.exp(logv[owner])
        sims = simulate_many(np.stack(tables), [params], np.arange(len(tables)),
                             np.zeros(len(tables), int), angles, speeds)  # fmt: skip
        self.shots += len(tables)
        self.calls += 1
        for i in range(self.n):
            sel = np.flatnonzero(owner == i)
            res, _ = features(sims.final[sel], sims.pocket[sel], sims.first_contact[sel],
                              self.obs[i], self.pockets)  # fmt: skip
            # (4, 2 × object balls); an outcome the noise changes (another contact, a ball
            # dropped) is a secant of metres over millimetres: the record keeps little weight.
            J = (res[:-1] - res[-1]).T / h
            w, v = np.linalg.eigh(np.eye(4) + J @ J.T)
            self.whiten[i] = (v / np.sqrt(w)) @ v.T

    def centres(self, lam) -> np.ndarray:
        """(N,) the log speed each record's prior is centred on (its power's, or its known)."""
        return np.where(np.isnan(self.anchor), lam[np.maximum(self.power_of, 1) - 1], self.anchor)

    def power_logs(self, logv) -> np.ndarray:
        """The three log power speeds: the median of their records' log speeds (the starting
        speed for a power with no records)."""
        lam = np.log(np.array(self.start.powers.speeds, float))
        for p in POWERS:
            sel = self.power_of == p
            if sel.sum() >= 1:
                lam[p - 1] = float(np.median(logv[sel]))
        return lam

    def rho(self, sq):
        """The robust loss of squared residual norms ``sq`` (in σ_pos²) and its slope (the
        IRLS weight)."""
        return robust(sq, self.bounded)

    def loss(self, data):
        """The robust loss of each record's residuals and its weight (IRLS)."""
        return self.rho((data**2).sum(1) / self.sig_pos**2)

    def residuals(self, z, data):
        """The weights, the prior residual parts and the objective."""
        u, lam, delta, logv = self.split(z)
        rho, w = self.loss(data)
        r_a = delta / self.sig_a
        r_v = (logv - self.centres(lam)) / self.sig_l
        r_u = u * self.active
        cost = rho.sum() + (r_a**2).sum() + (r_v**2).sum() + (r_u**2).sum()
        return w, r_a, r_v, r_u, cost

    def record_costs(self, z, data) -> np.ndarray:
        """(N,) each record's share of the objective: its robust data term and its priors."""
        _, lam, delta, logv = self.split(z)
        return (self.loss(data)[0] + (delta / self.sig_a) ** 2
                + ((logv - self.centres(lam)) / self.sig_l) ** 2)  # fmt: skip

    def cost(self, z, data) -> float:
        return self.residuals(z, data)[-1]

    def update_sigmas(self, z, data, noise: bool = True) -> None:
        """``σ_pos`` from the residuals; with ``noise`` also ``σ_θ``, ``σ_v`` from the fitted
        aim and speed offsets."""
        _, lam, delta, logv = self.split(z)
        centre = self.centres(lam)
        # Robust: a record's residual norm is σ_pos · χ with 2 degrees of freedom (4 residuals,
        # 2 taken by its nuisances), whose median is σ_pos √(2 ln 2).
        scale = np.median(np.sqrt((data**2).sum(1))) / math.sqrt(2 * math.log(2))
        self.sig_pos = max(float(scale), MIN_SIGMA[2])
        if not noise:
            return
        # EM: the spread of the fitted offsets plus their own uncertainty (else the prior
        # shrinks them, the next round's prior is narrower, and the σ's collapse).
        self.sig_a = max(math.sqrt(np.mean(delta**2 + self.post_var[:, 0])), MIN_SIGMA[0])
        by_power = np.isnan(self.anchor)  # a known speed says nothing of the robot's spread
        if by_power.any():
            self.sig_v = max(math.sqrt(np.mean(((logv - centre) ** 2 + self.post_var[:, 1])[
                by_power])), MIN_SIGMA[1])  # fmt: skip
