"""The fit's outcome: values with their uncertainties, the noise and the model error left.

Uncertainties come from the curvature: the inverse of the reduced Gauss–Newton matrix ``A`` at
the fit (the nuisances projected out, so it is the uncertainty marginal over them), or the robust
sandwich ``A⁻¹ B A⁻¹`` (``B`` the scatter of the records' gradients) where that is larger; the
noise σ's as ``σ / √(2N)``. A constant whose uncertainty stays above ``OBSERVED`` × its prior
width is reported unobserved (kept at its start); a figure fitted but not observed to
``TARGET_REL`` by these records (physics.calibrate.observe: its 95 % interval, the objective's
rise) is reported so, with how many more shots of the kind that observes it would.

The model error, ``noise.model_rel``: two parts added in quadrature. The statistical part is the
relative change of the constants that explains the residual spread left after the fit beyond the
spread the table-state noise alone gives (``noise.position``, simulated on each record's shot),
through the fitted sensitivities. The systematic part, :data:`SYSTEMATIC_REL`, is what no set of
records can show: where a table does something the model does not, the constants bend to the
records' average, every record agrees with them, and the curvature claims an exact model's
precision. It is measured against tables whose constants are known and whose physics the
project did not write: ``poolbot bench calibrate --world pooltool --curve …`` prints the root
mean square relative error of the constants fitted from 100 records on each drawn pooltool
table (session 9: 2.2–3.5 %, median 2.7 %; table 4's fit had e_cushion +4.3 % at ±0.19 % and
the nose friction −7.8 % at ±0.29 %, and planned with model_rel 0 it potted 69 % of attempts
for a predicted 94 %, a one-off script; see README, Calibration). Tried and not kept
(session 9): the σ whose simulated odds best explain which balls the records dropped (no
power: 100 records of an exact model and of one 10 % off gave the same likelihood within its
Monte Carlo noise), and the between-group variance of the constants fitted
per power (a random-effects meta-analysis: each power's speed, fitted per group, takes in a
mismatch that runs with the speed, and one common to every record shows in no group).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from physics.calibrate.batch import simulate_many
from physics.calibrate.constants import POWERS, held, value, with_constants, with_speeds
from physics.calibrate.features import features, nominal_speed
from physics.calibrate.observe import RISE_95, TARGET_REL, Z95, curvature_ok, relative_sigmas
from physics.calibrate.problem import CAUCHY, Problem
from physics.calibrate.report import residual_table
from physics.params import Params

MIN_PER_POWER = 3  # a power with fewer records keeps its starting speed
# The systematic model error of fitted constants (see the module): the root mean square relative
# error of the constants fitted from 100 records on pooltool's drawn tables (the learning
# curve's "rms const" column: 2.2–3.5 %, median 2.7 %, session 9), rounded up.
SYSTEMATIC_REL = 0.03
VISION_SAMPLES = 3  # noisy table states a record for the model-error floor


@dataclass
class FitResult:
    """Fitted values with their uncertainties, starting values, residuals and messages."""

    # path -> {"value", "sigma", "start", "observed", "prior_sigma", "to_target" (observed to
    # TARGET_REL at 95 %: physics.calibrate.observe), "profile_rise" ([down, up] or None)}
    constants: dict
    powers: list  # per power: {"value", "sigma", "start", "records", "observed", "to_target", ...}
    noise: dict  # angle_deg, speed_rel, model_rel: {"value", "sigma", "start"}
    sigma_pos: float  # m, the residual position scale at the fit
    residuals_before: dict
    residuals_after: dict
    residuals_fitted_shots: dict
    messages: list  # what would help: unobserved constants, contradictions
    records: int
    seconds: float
    simulated_shots: int
    simulation_calls: int = 0  # batches simulated (each one compiled call)
    offsets: np.ndarray = field(repr=False, default=None)  # (N, 2) per-shot aim, log-speed
    held: dict = field(default_factory=dict)  # path -> {"value", "why"}: kept at the start
    target_rel: float = TARGET_REL  # the precision "to_target" is tested to (the dashboard's mark)

    def fitted_values(self) -> dict[str, dict]:
        """``{section: {key: value}}`` of the observed constants only (the fitted file)."""
        out: dict[str, dict] = {}
        for path, c in self.constants.items():
            if c["observed"]:
                section, key = path.split(".")
                out.setdefault(section, {})[key] = c["value"]
        out["powers"] = {"speeds": [p["value"] for p in self.powers]}
        out["noise"] = {k: v["value"] for k, v in self.noise.items()}
        return out

    def to_toml(self) -> str:
        lines = [f"# poolbot calibrate: fitted from {self.records} shot records "
                 "(only the fitted keys; the rest keep their defaults)"]  # fmt: skip
        for section, kv in self.fitted_values().items():
            lines.append(f"\n[{section}]")
            for key, v in kv.items():
                text = "[" + ", ".join(f"{x:.5g}" for x in v) + "]" if isinstance(v, list) else (
                    f"{v:.5g}")  # fmt: skip
                lines.append(f"{key} = {text}")
        return "\n".join(lines) + "\n"

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("offsets")
        return d


def sigmas(A) -> np.ndarray:
    try:
        cov = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(A)
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def sandwich_sigmas(A, grads) -> np.ndarray:
    """The robust (sandwich) uncertainty ``A⁻¹ B A⁻¹``, ``B`` the records' gradient scatter: it
    holds where the residuals are not the Gaussian noise the curvature assumes."""
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(A)
    cov = inv @ (grads.T @ grads) @ inv
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def build_result(prob: Problem, z, data, jac, sd, records, params: Params, t0,
                 precise=None) -> FitResult:  # fmt: skip
    """The result (``precise``: :func:`physics.calibrate.observe.to_target`'s answer; without
    it, the curvature's alone)."""
    u, lam, delta, logv = prob.split(z)
    k = prob.k
    vals = prob.values(u)
    messages = []
    constants = {}
    # How many shots observe each constant so far: those whose residuals it moves.
    moves = (np.abs(jac) * prob.ps[None, None, :]).max(axis=1) > 0.2 * prob.sig_pos
    if precise is None:
        rel_all = relative_sigmas(prob, z, sd)
        ok_all = curvature_ok(rel_all, TARGET_REL)
        rises: dict = {}
    else:
        ok_all, rel_all, rises = precise
    for j, c in enumerate(prob.consts):
        observed = bool(prob.active[j])
        ok = bool(observed and ok_all[j])
        constants[c.path] = {"value": float(vals[j]), "sigma": float(sd[j] * c.prior_sigma),
                             "start": float(prob.c0[j]), "observed": observed,
                             "prior_sigma": c.prior_sigma, "to_target": ok,
                             "profile_rise": list(rises[j]) if j in rises else None}  # fmt: skip
        n_obs = int(moves[:, j].sum())
        if not observed:
            messages.append(f"{c.path} is not observed by these shots (kept at {prob.c0[j]:.4g}): "
                            f"record ≥ "
                            f"{_more(n_obs, None)} {c.observed_by}")  # fmt: skip
        elif not ok:
            messages.append(_not_to_target(c.path, rel_all[j], rises.get(j), n_obs,
                                           c.observed_by))  # fmt: skip
    powers = []
    for p in POWERS:
        n_p = int(((prob.power_of == p) & np.isnan(prob.anchor)).sum())
        v = float(math.exp(lam[p - 1]))
        observed = n_p >= MIN_PER_POWER
        start_v = float(params.powers.speeds[p - 1])
        ok = bool(observed and ok_all[k + p - 1])
        powers.append({"value": v if observed else start_v, "sigma": float(v * sd[k + p - 1]),
                       "start": start_v, "records": n_p, "observed": observed, "to_target": ok,
                       "profile_rise": list(rises[k + p - 1]) if k + p - 1 in rises else None})
        if observed and not ok:
            messages.append(_not_to_target(f"power {p} speed", rel_all[k + p - 1],
                                           rises.get(k + p - 1), n_p, f"shots of power {p}"))
        if not observed:
            messages.append(f"power {p} speed is unobserved ({n_p} records): record ≥ "
                            f"{MIN_PER_POWER - n_p} more shots of power {p}")  # fmt: skip
    n = prob.n
    fitted = with_constants(params, {c: constants[c]["value"] for c in constants})
    fitted = with_speeds(fitted, [p["value"] for p in powers])
    offsets = np.stack([delta, logv - np.log([nominal_speed(o, fitted) for o in prob.obs])], 1)
    spread_rel, reach = _model_error(prob, fitted, z, data, jac)
    model_rel = math.hypot(spread_rel, SYSTEMATIC_REL)
    noise = {
        "angle_deg": {"value": math.degrees(prob.sig_a),
                      "sigma": math.degrees(prob.sig_a) / math.sqrt(2 * n),
                      "start": params.noise.angle_deg},
        "speed_rel": {"value": prob.sig_v, "sigma": prob.sig_v / math.sqrt(2 * n),
                      "start": params.noise.speed_rel},
        "model_rel": {"value": model_rel, "sigma": math.nan, "start": params.noise.model_rel,
                      "spread": spread_rel, "systematic": SYSTEMATIC_REL},
    }  # fmt: skip
    # A record contradicts the fit when its residual is beyond what the table-state noise
    # alone gives it (a chaotic path is far off at the truth too: 10–20 % of the bench's
    # records, 9–16 cm, once σ_pos is down at the noise's ~2 mm).
    s = np.maximum((data**2).sum(1) - reach, 0.0) / prob.sig_pos**2
    outliers = np.flatnonzero(s > (2 * CAUCHY) ** 2)
    if len(outliers) > 0.25 * n:
        worst = [prob.obs[i].rec.source for i in outliers[np.argsort(-s[outliers])][:5]]
        messages.append(f"{len(outliers)} of {n} records contradict the fit (residual over "
                        f"{2 * CAUCHY:.0f} σ beyond the table-state noise's; worst "
                        f"{', '.join(worst)}): recorded on another table, balls moved by hand, "
                        "or a model this table does not follow")  # fmt: skip
    held_out = {path: {"value": value(params, path), "why": why} for path, why in held(params)}
    before = residual_table(records, params)
    after = residual_table(records, fitted)
    at_shots = residual_table(records, fitted, offsets)
    return FitResult(
        constants=constants, powers=powers, noise=noise, sigma_pos=prob.sig_pos,
        residuals_before=before, residuals_after=after, residuals_fitted_shots=at_shots,
        messages=messages, records=n, seconds=time.perf_counter() - t0,
        simulation_calls=prob.calls,
        simulated_shots=prob.shots, offsets=offsets, held=held_out,
    )  # fmt: skip


def _not_to_target(name: str, rel: float, rises, n_obs: int, kind: str) -> str:
    """The message for a figure fitted but not observed to ``TARGET_REL``: why, and about how
    many more shots of ``kind`` would observe it to that."""
    return (f"{name} is not observed to ±{100 * TARGET_REL:.0f} % by these records "
            f"({_why(rel, rises)}): {_about(rel, rises)} {_more(n_obs, rel, rises)} more {kind} "
            "would observe it to that")


def _why(rel: float, rises) -> str:
    """Which condition of physics.calibrate.observe a figure failed, in words."""
    if Z95 * rel > TARGET_REL:
        return f"±{100 * rel:.1f} % at 1 σ, ±{100 * Z95 * rel:.1f} % at 95 %"
    low = min(rises)
    moved = (f"rises only {low:.1f}" if low > 0 else
             f"does not rise ({low:+.1f}: the fit is no minimum along it)")  # fmt: skip
    return (f"the objective {moved} with it {100 * TARGET_REL:.0f} % off, {RISE_95:.2f} needed "
            "at 95 %")  # fmt: skip


def _about(rel: float, rises) -> str:
    """"about", or "at least" where the objective did not rise (the count is then a floor)."""
    flat = rises is not None and Z95 * rel <= TARGET_REL and min(rises) <= 0
    return "at least" if flat else "about"


def _more(n_obs: int, rel: float | None, rises=None) -> int:
    """Shots of the observing kind to observe a figure to ``TARGET_REL`` at 95 % (its
    uncertainty ∝ 1/√shots, the objective's rise ∝ shots), or to observe it at all (``rel``
    None)."""
    if rel is None or n_obs == 0:
        return 10
    need = (Z95 * rel / TARGET_REL) ** 2
    if rises is not None and Z95 * rel <= TARGET_REL:
        need = RISE_95 / min(rises) if min(rises) > 0 else 4.0  # no rise: a floor, 4 × as many
    return max(1, math.ceil(n_obs * (need - 1)))


def _noisy(balls, sigma: float, rng, params: Params):
    """``balls`` each moved by σ ``sigma`` per axis, or None where two would overlap."""
    out = balls + sigma * rng.standard_normal(balls.shape)
    p = out[~np.isnan(out[:, 0])]
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p))
    return out if d.min() > 2 * params.ball.radius else None


def _model_error(prob: Problem, fitted: Params, z, data, jac) -> tuple[float, np.ndarray]:
    """Relative σ of the constants that explains the residual spread beyond the table-state
    noise's (``noise.position``: each record's shot simulated from a few noisy table states, one
    batch), and how far those states moved each record's data at most (squared, m²)."""
    _, _, delta, logv = prob.split(z)
    rng = np.random.default_rng(0)
    sigma = fitted.noise.position
    tables, owner = [], []
    for i, o in enumerate(prob.obs):
        for _ in range(VISION_SAMPLES if sigma > 0 else 0):
            table = _noisy(o.rec.before, sigma, rng, fitted)
            if table is not None:
                tables.append(table)
                owner.append(i)
    floor = np.full(prob.n, 4 * sigma**2)
    reach = floor.copy()  # the farthest a noisy table state moved each record's data, m²
    if tables:
        owner = np.array(owner)
        sims = simulate_many(np.stack(tables), [fitted], np.arange(len(tables)),
                             np.zeros(len(tables), int), [prob.obs[i].angle + delta[i] for i
                             in owner], np.exp(logv[owner]))  # fmt: skip
        prob.shots += len(tables)
        for i in range(prob.n):
            sel = np.flatnonzero(owner == i)
            if not len(sel):
                continue
            res, _ = features(sims.final[sel], sims.pocket[sel], sims.first_contact[sel],
                              prob.obs[i], prob.pockets)  # fmt: skip
            res = res @ prob.whiten[i].T  # as the fit's data are
            moved = ((res - data[i]) ** 2).sum(1)
            floor[i] += np.mean(moved)
            reach[i] += np.max(moved)
    # Sensitivity of each record's residuals to all constants scaled by 1 + ε (d/dε).
    vals = prob.values(prob.split(z)[0])
    sens = ((jac * (vals / prob.ps)[None, None, :]).sum(axis=2) ** 2).sum(axis=1)
    ok = (data**2).sum(1) < (2 * CAUCHY * prob.sig_pos) ** 2  # outliers say nothing here
    excess = ((data**2).sum(1) - floor)[ok].sum()
    return float(math.sqrt(max(excess, 0.0) / max(sens[ok].sum(), 1e-12))), reach
