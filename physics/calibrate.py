"""``poolbot calibrate``: the table's constants fitted from the robot's own shot records.

What is fitted
    The physics constants of :data:`CONSTANTS` (one line each: the ``Params`` path, bounds, a
    Gaussian prior around the starting value, and the kind of shot that observes it; a path
    ``Params`` does not have is skipped, so keys of other collision models slot in by one line),
    the three power speeds, the execution noise (aim σ, speed σ) and the model error left after
    the fit (``noise.model_rel``).

The method: errors-in-variables least squares, solved by Levenberg–Marquardt
    Each record's shot was executed with its own unknown aim error ``δ_i`` and launch speed
    ``v_i``: these are fitted too, two nuisance unknowns a record, with the noise model as their
    prior (``δ_i ~ N(0, σ_θ)``, ``log v_i ~ N(log v_p, σ_v)`` for power ``p``, or
    ``N(log speed, KNOWN_SPEED_REL)`` around the record's known ``"speed"``). The data of a
    record are the informative features only — where
    the cue ball and the ball it touched first stop (a pocketed ball counts as resting at its
    pocket, a ball the simulation touches but the photo shows unmoved as resting where it was),
    which also scores first contact and balls dropped; secondary balls are chaotic and left out.
    Each feature residual is divided by the position scale ``σ_pos`` and a record's squared
    residual goes through a Cauchy loss (``c = CAUCHY``), so a record the model cannot explain
    (a shot that kissed a third ball) weighs little.

    First a coordinate search finds the basin: on ``SEARCH_RECORDS`` records, each constant in
    turn over a few values round the best so far (sweeps of ``SEARCH_STEPS`` prior σ), scored
    with each record's aim and speed the best of a grid and each power's speed the best for its
    records (a cheap profile objective, ``SEARCH_SIGMA_POS`` wide). Then Levenberg–Marquardt on
    all records with every record's two nuisances projected out (variable projection: the outer
    step is in the constants and the three power speeds only, the nuisances follow by their
    linearised optimum and a small grid round it).

    Every Jacobian is a finite difference from batch simulation through :func:`physics.simulate`
    (new parameters never recompile): one call per record holds its shot and the shots with the
    aim and the speed nudged (all nuisance derivatives), and one call per record and constant
    the shot under the nudged constant. A derivative whose nudge changes the outcome (another
    first contact, a ball dropped or not) is taken as zero. The power speeds enter only the
    priors, so their columns are exact. Levenberg–Marquardt runs in ``ROUNDS``; between rounds
    ``σ_θ``, ``σ_v`` (the spread of the fitted ``δ_i``, ``log v_i`` plus their own variance: EM)
    and ``σ_pos`` (the robust spread of the residuals) are re-estimated, and a constant the
    records do not observe is put back to its starting value and left out. Each round starts
    with every record's ``δ_i, v_i`` refined by shrinking grids (``ZOOM``, one call a record a
    stage); the first starts from a grid of aim offsets (the noise model's, and round the aim
    the first object ball's path implies) × ``SCAN_SPEEDS``.

Uncertainties
    From the curvature: the inverse of the reduced Gauss–Newton matrix ``A`` at the fit (the
    nuisances projected out, so it is the uncertainty marginal over them), with ``σ_pos``
    re-estimated from the residuals — or the robust sandwich ``A⁻¹ B A⁻¹`` (``B`` the scatter of
    the records' gradients) where that is larger; the noise σ's as ``σ / √(2N)``. A constant
    whose uncertainty stays above ``OBSERVED`` × its prior width is reported unobserved, with
    how many more shots of the kind that observes it would bring it to ``TARGET_REL``.

What the records cannot tell
    Rest positions do not change when every launch speed² and both frictions are scaled alike
    (the balls run the same paths, only slower): only ``v_p² / μ_r`` and ``μ_s / μ_r`` are
    observed. Records with a known launch speed (``"speed"``) fix the scale; without them rolling
    friction stays at its starting value (its prior) and the speeds absorb the scale, which
    predicts the same paths, so the planner plays the same.

The model error
    ``noise.model_rel``: the relative change of the frictions and restitutions that explains the
    residual spread left after the fit beyond the spread the table-state noise alone gives
    (``noise.position``, simulated on each record's shot), through the fitted sensitivities.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from physics.errors import BadInput
from physics.jsonable import plain
from physics.params import Params
from physics.records import ShotRecord, read_records


@dataclass(frozen=True)
class Constant:
    """A fitted physics constant: its ``Params`` path, bounds, prior and who observes it."""

    path: str  # "section.key"
    lo: float
    hi: float
    prior_sigma: float  # 1 σ of the Gaussian prior around the starting value (same unit)
    observed_by: str  # the kind of shot that observes it, for the "record more" message


CONSTANTS: tuple[Constant, ...] = (
    Constant("physics.sliding_friction", 0.05, 0.6, 0.1,
             "shots where the cue ball meets a ball within ~1 m, still sliding (stun, follow)"),
    Constant("physics.rolling_friction", 0.002, 0.05, 0.005,
             'shots with a known launch speed ("speed" in the record) that stop on the cloth'),
    Constant("physics.restitution_ball", 0.7, 1.0, 0.05,
             "shots where the cue ball hits an object ball nearly full and both stop on the cloth"),
    Constant("physics.restitution_cushion", 0.5, 1.0, 0.1,
             "shots where the cue ball rebounds off a cushion and stops without a second one"),
    Constant("physics.cushion_friction", 0.0, 0.6, 0.15,
             "shots where the cue ball meets a cushion at 20–60° from square"),
)  # fmt: skip

POWERS = (1, 2, 3)
KNOWN_SPEED_REL = 0.01  # σ of a record's known launch speed ("speed"), relative
MIN_RECORDS = 10  # fewer usable records give no fit
MIN_PER_POWER = 3  # a power with fewer records keeps its starting speed
ROUNDS = (8, 4, 2)  # Levenberg–Marquardt iterations of each round
POLISH_ITERATIONS = 2  # Gauss–Newton steps of the nuisances after each outer step
JUMP_COST = 2.0  # a record whose cost rises more than this in a step is searched again
LM_TRIES = 6  # damping increases (× 5) tried before a round stops
CAUCHY = 3.0  # Cauchy loss scale, in σ_pos (a record's residual norm)
OBSERVED = 0.5  # a constant is observed when its uncertainty is below this × its prior σ
TARGET_REL = 0.03  # the precision the "record more" message aims for, relative
SCAN_ANGLES = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])  # start grid of aim offsets, × σ_θ
SCAN_SPEEDS = np.exp(np.linspace(-0.3, 0.3, 6))  # start grid of speed factors
SCAN_IMPLIED = np.radians([-0.05, -0.02, 0.0, 0.02, 0.05])  # round the implied aim, rad
# Zoom grids of each record's aim and speed: (half-width in σ_θ, half-width in log speed).
ZOOM = ((0.4, 0.06), (0.1, 0.015), (0.025, 0.004))
ZOOM_POINTS = (7, 9)  # aim × speed points of a zoom grid (63 shots: the simulator's small queue)
H_ANGLE = 2e-4  # rad: aim nudge of the finite differences
H_LOG_SPEED = 1e-3  # log-speed nudge
H_PRIOR = 0.05  # constant nudge, in prior σ
SEARCH_SIGMA_POS = 0.05  # m: position scale of the global search
START_SIGMA_POS = 0.02  # m: position scale of the first round (wide: far records still pull)
MIN_SIGMA = (math.radians(0.005), 0.001, 0.0005)  # floors of σ_θ (rad), σ_v, σ_pos (m)
SEARCH_RECORDS = 16  # records the global search uses
SEARCH_STEPS = (1.0, 0.5, 0.25)  # its sweeps' steps, in prior σ
SEARCH_MULTIPLES = (-2, -1, 1, 2)  # values tried round the best, in steps
SEARCH_SPEEDS, SEARCH_SPEED_SPAN = 15, 0.3  # its speed grid: points over ± this log speed
SEARCH_IMPLIED = np.radians([-0.03, 0.0, 0.03])  # its aim offsets round the implied aim
VISION_SAMPLES = 3  # noisy table states a record for the model-error floor


def available(params: Params) -> list[Constant]:
    """The constants of :data:`CONSTANTS` this ``Params`` has."""
    out = []
    for c in CONSTANTS:
        section, key = c.path.split(".")
        if hasattr(getattr(params, section, None), key):
            out.append(c)
    return out


def value(params: Params, path: str) -> float:
    section, key = path.split(".")
    return float(getattr(getattr(params, section), key))


def with_constants(params: Params, values: dict[str, float]) -> Params:
    """``params`` with ``{path: value}`` applied (a cheap ``dataclasses.replace``)."""
    by_section: dict[str, dict[str, float]] = {}
    for path, v in values.items():
        section, key = path.split(".")
        by_section.setdefault(section, {})[key] = float(v)
    return dataclasses.replace(params, **{
        s: dataclasses.replace(getattr(params, s), **kv) for s, kv in by_section.items()
    })  # fmt: skip


# ---------------------------------------------------------------- features of one record


@dataclass
class _Obs:
    """What a record shows, prepared once."""

    rec: ShotRecord
    moved: np.ndarray  # (16,) bool
    pocketed: frozenset  # balls present before and absent after
    angle: float
    power: int | None  # None: known speed
    log_anchor: float | None  # log of the known speed


def _prepare(records: list[ShotRecord]) -> list[_Obs]:
    from physics.records import _moved

    out = []
    for r in records:
        gone = ~np.isnan(r.before[:, 0]) & np.isnan(r.after[:, 0])
        out.append(_Obs(
            rec=r, moved=_moved(r.before, r.after), pocketed=frozenset(np.flatnonzero(gone)),
            angle=r.angle, power=None if r.speed is not None else r.power,
            log_anchor=None if r.speed is None else math.log(r.speed),
        ))  # fmt: skip
    return out


def _pockets(params: Params) -> np.ndarray:
    L, W = params.table.length, params.table.width
    return np.array([[0, 0], [L / 2, 0], [L, 0], [L, W], [L / 2, W], [0, W]], float)


def _resting(pos, pocket, ref, pockets):
    """A ball's position with a pocketed one at its pocket (``pocket`` −1: the pocket nearest
    ``ref``, for a ball the photo does not show)."""
    if not np.isnan(pos[0]):
        return pos
    if pocket >= 0:
        return pockets[pocket]
    return pockets[np.argmin(np.linalg.norm(pockets - ref, axis=1))]


def _features(sim, obs: _Obs, pockets) -> tuple[np.ndarray, list]:
    """Residuals (S, 4) in m — cue ball, first object ball — of the S shots of ``sim`` against
    the record, and each shot's outcome key (first contact, cue and object ball dropped)."""
    r = obs.rec
    res = np.zeros((len(sim), 4))
    keys = []
    movers = np.flatnonzero(obs.moved[1:]) + 1
    for s in range(len(sim)):
        final, pocket, f = sim.final[s], sim.pocket[s], int(sim.first_contact[s])
        cb_sim = _resting(final[0], pocket[0], r.after[0], pockets)
        cb_obs = _resting(r.after[0], -1, cb_sim, pockets)
        res[s, :2] = cb_sim - cb_obs
        if f >= 1:
            ob_sim = _resting(final[f], pocket[f], r.after[f], pockets)
            ob_obs = r.before[f] if not obs.moved[f] else _resting(r.after[f], -1, ob_sim, pockets)
            res[s, 2:] = ob_sim - ob_obs
        elif len(movers):
            # The simulated cue ball touches nothing, the photo shows the nearest mover moved.
            g = movers[np.argmin(np.linalg.norm(r.before[movers] - r.before[0], axis=1))]
            res[s, 2:] = r.before[g] - _resting(r.after[g], -1, r.before[g], pockets)
        keys.append((f, bool(pocket[0] >= 0), bool(f >= 1 and pocket[f] >= 0)))
    return res, keys


def _implied_aim(obs: _Obs, params: Params) -> float | None:
    """The aim offset (rad) that the photo implies for a shot whose cue ball went straight to
    a ball that moved (a centre-struck cue ball runs straight until its first contact, and the
    object ball leaves along the line of centres): the mover nearest the shot line, its
    displacement taken as that line. None when no object ball moved."""
    r = obs.rec
    movers = np.flatnonzero(obs.moved[1:]) + 1
    seen = [b for b in movers if not np.isnan(r.after[b, 0])]
    if not seen:
        return None
    d = np.array([math.cos(obs.angle), math.sin(obs.angle)])
    rel = r.before[seen] - r.before[0]
    ahead = rel @ d
    side = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])
    cost = np.where(ahead > 0, side, np.inf)
    if not np.isfinite(cost.min()):
        return None
    b = seen[int(np.argmin(cost))]
    move = r.after[b] - r.before[b]
    normal = move / max(np.hypot(*move), 1e-9)
    contact = r.before[b] - 2 * params.ball.radius * normal
    aim = math.atan2(*(contact - r.before[0])[::-1])
    off = (aim - obs.angle + math.pi) % (2 * math.pi) - math.pi
    return off if abs(off) < math.radians(3.0) else None


# ---------------------------------------------------------------- batch simulation


def _simulate(obs: _Obs, params: Params, angles, speeds):
    from physics import simulate

    return simulate(obs.rec.before, np.asarray(angles, float), np.asarray(speeds, float), params)


def nominal_speed(obs_or_rec, params: Params) -> float:
    rec = obs_or_rec.rec if isinstance(obs_or_rec, _Obs) else obs_or_rec
    return rec.speed if rec.speed is not None else params.power_speed(rec.power)


def residual_table(records: list[ShotRecord], params: Params, offsets=None) -> dict:
    """Prediction error of ``records`` under ``params``: each shot as sent (aim as recorded, the
    power's speed), or with the fitted per-shot ``offsets`` ((N, 2): aim offset rad, log-speed
    offset from the nominal speed). Figures: cue-ball and first-object-ball rest error (median,
    RMS, mm), first contact agreement and balls-dropped agreement (share of records)."""
    obs = _prepare(records)
    pockets = _pockets(params)
    cb, ob, fc_ok, pot_ok = [], [], [], []
    for i, o in enumerate(obs):
        da, dl = (0.0, 0.0) if offsets is None else offsets[i]
        sim = _simulate(o, params, [o.angle + da], [nominal_speed(o, params) * math.exp(dl)])
        res, _ = _features(sim, o, pockets)
        cb.append(np.hypot(*res[0, :2]))
        ob.append(np.hypot(*res[0, 2:]))
        f = int(sim.first_contact[0])
        movers = set(np.flatnonzero(o.moved[1:]) + 1)
        fc_ok.append(f in movers if f >= 1 else not movers)
        dropped = frozenset(np.flatnonzero(sim.pocket[0] >= 0))
        pot_ok.append(dropped == o.pocketed)
    cb, ob = np.array(cb) * 1e3, np.array(ob) * 1e3
    return {
        "records": len(obs),
        "cue_rest_mm_median": float(np.median(cb)), "cue_rest_mm_rms": float(_rms(cb)),
        "object_rest_mm_median": float(np.median(ob)), "object_rest_mm_rms": float(_rms(ob)),
        "first_contact_agree": float(np.mean(fc_ok)), "pocketed_agree": float(np.mean(pot_ok)),
    }  # fmt: skip


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


# ---------------------------------------------------------------- the fit


@dataclass
class FitResult:
    """Fitted values with their uncertainties, starting values, residuals and messages."""

    constants: dict  # path -> {"value", "sigma", "start", "observed", "prior_sigma"}
    powers: list  # per power: {"value", "sigma", "start", "records", "observed"}
    noise: dict  # angle_deg, speed_rel, model_rel: {"value", "sigma", "start"}
    sigma_pos: float  # m, the residual position scale at the fit
    residuals_before: dict
    residuals_after: dict
    residuals_fitted_shots: dict
    messages: list  # what would help: unobserved constants, contradictions
    records: int
    seconds: float
    simulated_shots: int
    offsets: np.ndarray = field(repr=False, default=None)  # (N, 2) per-shot aim, log-speed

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


class _Problem:
    """The least-squares problem: unknowns ``z = [u (constants, in prior σ from the start),
    log v_p (3), δ_i (N), log v_i (N)]``."""

    def __init__(self, obs: list[_Obs], start: Params, consts: list[Constant], say):
        self.obs, self.start, self.say = obs, start, say
        self.consts = consts
        self.active = np.ones(len(consts), bool)
        self.pockets = _pockets(start)
        self.n = len(obs)
        self.k = len(consts)
        self.c0 = np.array([value(start, c.path) for c in consts])
        self.ps = np.array([c.prior_sigma for c in consts])
        self.lo = (np.array([c.lo for c in consts]) - self.c0) / self.ps
        self.hi = (np.array([c.hi for c in consts]) - self.c0) / self.ps
        self.sig_a = max(math.radians(start.noise.angle_deg), MIN_SIGMA[0])
        self.sig_v = max(start.noise.speed_rel, MIN_SIGMA[1])
        self.sig_pos = START_SIGMA_POS
        self.power_of = np.array([o.power or 0 for o in obs])
        self.anchor = np.array([np.nan if o.log_anchor is None else o.log_anchor for o in obs])
        self.shots = 0
        self.post_var = np.zeros((self.n, 2))  # each record's nuisance variances (δ, log v)
        self.grads = np.zeros((self.n, self.k + 3))  # each record's share of the gradient

    # z slicing
    def split(self, z):
        k, n = self.k, self.n
        return z[:k], z[k : k + 3], z[k + 3 : k + 3 + n], z[k + 3 + n :]

    @property
    def sig_l(self) -> np.ndarray:
        """(N,) σ of each record's log-speed prior: the robot's speed σ around its power's
        speed, or ``KNOWN_SPEED_REL`` around a known one."""
        return np.where(np.isnan(self.anchor), self.sig_v, KNOWN_SPEED_REL)

    def params_at(self, u) -> Params:
        vals = self.c0 + self.ps * np.clip(u, self.lo, self.hi)
        return with_constants(self.start, {c.path: v for c, v in zip(self.consts, vals,
                                                                     strict=True)})  # fmt: skip

    def run(self, params: Params, angles_of, speeds_of) -> list:
        """Per record, the residuals (S, 4) and outcome keys of its shots under ``params``."""
        out = []
        for i, o in enumerate(self.obs):
            a, v = angles_of(i), speeds_of(i)
            sim = _simulate(o, params, a, v)
            self.shots += len(a)
            out.append(_features(sim, o, self.pockets))
        return out

    def scan(self, u) -> tuple[np.ndarray, np.ndarray]:
        """Start values of every record's aim offset and log speed: the best of a grid of aim
        offsets (the noise model's, and round the aim that the first object ball's path
        implies) × speeds, under constants ``u``."""
        params = self.params_at(u)
        nominal = [math.log(nominal_speed(o, params)) for o in self.obs]
        speeds = np.log(SCAN_SPEEDS)
        offsets = []
        for o in self.obs:
            da = list(SCAN_ANGLES * self.sig_a)
            implied = _implied_aim(o, params)
            if implied is not None:
                da += list(implied + SCAN_IMPLIED)
            offsets.append(np.array(da))
        runs = self.run(params, lambda i: self.obs[i].angle + np.repeat(offsets[i], len(speeds)),
                        lambda i: np.exp(nominal[i] + np.tile(speeds, len(offsets[i]))))
        delta, logv = np.zeros(self.n), np.zeros(self.n)
        for i, (res, _) in enumerate(runs):
            grid_a = np.repeat(offsets[i], len(speeds))
            grid_l = np.tile(speeds, len(offsets[i]))
            s = (res**2).sum(1) / self.sig_pos**2
            cost = CAUCHY**2 * np.log1p(s / CAUCHY**2) + (grid_a / self.sig_a) ** 2
            j = int(np.argmin(cost))
            delta[i], logv[i] = grid_a[j], nominal[i] + grid_l[j]
        return delta, logv

    def refine(self, z, stages=ZOOM, only=None) -> np.ndarray:
        """Every record's (or the records ``only``'s) aim offset and log speed improved by grids
        shrinking round the current ones (one call a record a stage), under the current
        constants, speeds and σ's."""
        z = z.copy()
        u, lam, delta, logv = self.split(z)
        params = self.params_at(u)
        centre = self.centres(lam)
        obs = self.obs
        if only is not None:
            keep = self.obs
            self.obs = [obs[i] for i in only]
            d_all, l_all = delta, logv
            delta, logv, centre = delta[only].copy(), logv[only].copy(), centre[only]
        for half_a, half_l in stages:
            ga = np.linspace(-1.0, 1.0, ZOOM_POINTS[0]) * half_a * self.sig_a
            gl = np.linspace(-1.0, 1.0, ZOOM_POINTS[1]) * half_l
            ga, gl = np.repeat(ga, len(gl)), np.tile(gl, len(ga))
            # The current point is the grid's centre: a stage never makes a record worse.
            runs = self.run(params, lambda i, ga=ga: self.obs[i].angle + delta[i] + ga,
                            lambda i, gl=gl: np.exp(logv[i] + gl))  # fmt: skip
            for i, (res, _) in enumerate(runs):
                s = (res**2).sum(1) / self.sig_pos**2
                cost = (CAUCHY**2 * np.log1p(s / CAUCHY**2) + ((delta[i] + ga) / self.sig_a) ** 2
                        + ((logv[i] + gl - centre[i]) / self.sig_l[i]) ** 2)  # fmt: skip
                j = int(np.argmin(cost))
                delta[i] += ga[j]
                logv[i] += gl[j]
        if only is not None:
            self.obs = keep
            d_all[only], l_all[only] = delta, logv
        return z

    def centres(self, lam) -> np.ndarray:
        """(N,) the log speed each record's prior is centred on (its power's, or its known)."""
        return np.where(np.isnan(self.anchor), lam[np.maximum(self.power_of, 1) - 1], self.anchor)

    def profile_cost(self, u, idx) -> tuple[float, np.ndarray]:
        """The objective of constants ``u`` on records ``idx`` with every record's aim and speed
        taken as the best of a grid, and each power's speed as the best for its records: the
        global search's cheap objective. Returns it and the three log power speeds."""
        params = self.params_at(u)
        grid_l = np.linspace(-SEARCH_SPEED_SPAN, SEARCH_SPEED_SPAN, SEARCH_SPEEDS)
        lam0 = np.log(np.array(self.start.powers.speeds, float))
        profiles = {}
        for i in idx:
            o = self.obs[i]
            implied = _implied_aim(o, params)
            if implied is None:
                da = np.array([-1.0, 0.0, 1.0, 2.0]) * self.sig_a
            else:
                da = np.concatenate([[0.0], implied + SEARCH_IMPLIED])
            base = o.log_anchor if o.log_anchor is not None else lam0[o.power - 1]
            a = np.repeat(da, len(grid_l))
            res, _ = _features(_simulate(o, params, o.angle + a, np.exp(base + np.tile(
                grid_l, len(da)))), o, self.pockets)  # fmt: skip
            self.shots += len(a)
            sq = (res**2).sum(1) / self.sig_pos**2
            cost = CAUCHY**2 * np.log1p(sq / CAUCHY**2) + (a / self.sig_a) ** 2
            profiles[i] = (base + grid_l, cost.reshape(len(da), len(grid_l)).min(0))
        total = float((np.clip(u, self.lo, self.hi) ** 2).sum())
        lam = lam0.copy()
        fine = np.linspace(-SEARCH_SPEED_SPAN, SEARCH_SPEED_SPAN, 4 * SEARCH_SPEEDS)
        for p in (0, *POWERS):
            members = [i for i in idx if (self.obs[i].power or 0) == p and
                       (p == 0) == (self.obs[i].log_anchor is not None)]  # fmt: skip
            if not members:
                continue
            if p == 0:  # known speeds: the prior is centred on each record's own
                for i in members:
                    ls, c = profiles[i]
                    total += float((c + ((ls - self.anchor[i]) / self.sig_l[i]) ** 2).min())
                continue
            options = lam0[p - 1] + fine
            per = np.zeros(len(options))
            for i in members:
                ls, c = profiles[i]
                per += (c[None, :] + ((ls[None, :] - options[:, None]) / self.sig_v) ** 2).min(1)
            j = int(np.argmin(per))
            total += float(per[j])
            lam[p - 1] = options[j]
        return total, lam

    def global_search(self, rng) -> np.ndarray:
        """Coordinate search of the constants (in prior σ) on a subset of the records: each in
        turn over a few values round the best so far, the others held, in sweeps of shrinking
        steps; the least-squares rounds then start in the right basin."""
        idx = np.sort(rng.permutation(self.n)[:SEARCH_RECORDS])
        best_u = np.zeros(self.k)
        best = self.profile_cost(best_u, idx)[0]
        for sweep, step in enumerate(SEARCH_STEPS):
            for j in range(self.k):
                for m in SEARCH_MULTIPLES:
                    u = best_u.copy()
                    u[j] = np.clip(u[j] + m * step, self.lo[j], self.hi[j])
                    if u[j] == best_u[j]:
                        continue
                    cost = self.profile_cost(u, idx)[0]
                    if cost < best:
                        best, best_u = cost, u
            self.say(f"    sweep {sweep + 1}: objective {best:.1f} ({len(idx)} records), constants "
                     + " ".join(f"{v:.4g}" for v in self.c0 + self.ps * best_u))  # fmt: skip
        return best_u

    def power_logs(self, logv, current=None) -> np.ndarray:
        lam = np.log(np.array(self.start.powers.speeds, float)) if current is None else current
        lam = lam.copy()
        for p in POWERS:
            sel = self.power_of == p
            if sel.sum() >= 1 and current is None:
                lam[p - 1] = float(np.median(logv[sel]))
        return lam

    def evaluate(self, z):
        """Residuals and their nuisance derivatives at ``z``: (data (N, 4) m, d/dδ (N, 4),
        d/dlogv (N, 4), outcome keys (N,), masks)."""
        u, _, delta, logv = self.split(z)
        params = self.params_at(u)
        runs = self.run(params,
                        lambda i: self.obs[i].angle + delta[i] + np.array([0.0, H_ANGLE, 0.0]),
                        lambda i: np.exp(logv[i] + np.array([0.0, 0.0, H_LOG_SPEED])))  # fmt: skip
        data = np.array([r[0][0] for r in runs])
        keys = [r[1][0] for r in runs]
        da = np.array([(r[0][1] - r[0][0]) / H_ANGLE if r[1][1] == r[1][0] else np.zeros(4)
                       for r in runs])  # fmt: skip
        dl = np.array([(r[0][2] - r[0][0]) / H_LOG_SPEED if r[1][2] == r[1][0] else np.zeros(4)
                       for r in runs])  # fmt: skip
        return data, da, dl, keys

    def constant_jacobian(self, z, data, keys) -> np.ndarray:
        """(N, 4, k) derivative of the data residuals by each active constant (in prior σ)."""
        u, _, delta, logv = self.split(z)
        jac = np.zeros((self.n, 4, self.k))
        for j in np.flatnonzero(self.active):
            uj = u.copy()
            step = H_PRIOR if uj[j] + H_PRIOR <= self.hi[j] else -H_PRIOR
            uj[j] += step
            runs = self.run(self.params_at(uj), lambda i: [self.obs[i].angle + delta[i]],
                            lambda i: [math.exp(logv[i])])  # fmt: skip
            for i, (res, k2) in enumerate(runs):
                if k2[0] == keys[i]:
                    jac[i, :, j] = (res[0] - data[i]) / step
        return jac

    def residuals(self, z, data):
        """The weighted residual vector parts and the objective."""
        u, lam, delta, logv = self.split(z)
        s = (data**2).sum(1) / self.sig_pos**2
        rho = CAUCHY**2 * np.log1p(s / CAUCHY**2)
        w = 1.0 / (1.0 + s / CAUCHY**2)
        centre = self.centres(lam)
        r_a = delta / self.sig_a
        r_v = (logv - centre) / self.sig_l
        r_u = u * self.active
        cost = rho.sum() + (r_a**2).sum() + (r_v**2).sum() + (r_u**2).sum()
        return w, r_a, r_v, r_u, cost

    def _record_system(self, i, z, data, da, dl, jac, w):
        """Record ``i``'s residuals (6,), nuisance Jacobian (6, 2) and outer Jacobian (6, k+3)
        (outer: the constants, in prior σ, and the three log power speeds)."""
        k = self.k
        _, lam, delta, logv = self.split(z)
        sw = math.sqrt(w[i]) / self.sig_pos
        centre = self.centres(lam)[i]
        prior = [delta[i] / self.sig_a, (logv[i] - centre) / self.sig_l[i]]
        r = np.concatenate([data[i] * sw, prior])
        jn = np.zeros((6, 2))
        jn[:4, 0], jn[:4, 1] = da[i] * sw, dl[i] * sw
        jn[4, 0], jn[5, 1] = 1.0 / self.sig_a, 1.0 / self.sig_l[i]
        jo = np.zeros((6, k + 3))
        jo[:4, :k] = jac[i] * sw
        if np.isnan(self.anchor[i]):
            jo[5, k + self.power_of[i] - 1] = -1.0 / self.sig_v
        return r, jn, jo

    def reduced_system(self, z, data, da, dl, jac):
        """Gauss–Newton matrix and gradient of the outer unknowns with every record's nuisances
        projected out (variable projection), and the nuisance update each outer step implies."""
        k = self.k
        w = self.residuals(z, data)[0]
        H = np.zeros((k + 3, k + 3))
        g = np.zeros(k + 3)
        parts = []
        for i in range(self.n):
            r, jn, jo = self._record_system(i, z, data, da, dl, jac, w)
            m_inv = np.linalg.inv(jn.T @ jn)
            proj = np.eye(6) - jn @ m_inv @ jn.T
            pj, pr = proj @ jo, proj @ r
            H += pj.T @ pj
            g += pj.T @ pr
            self.grads[i] = pj.T @ pr
            parts.append((r, jn, jo, m_inv))
            self.post_var[i] = m_inv[0, 0], m_inv[1, 1]
        u = self.split(z)[0]
        H[:k, :k] += np.diag(self.active.astype(float))
        g[:k] += u * self.active
        for j in np.flatnonzero(~self.active):
            H[j, j] += 1.0
        has_power = np.isnan(self.anchor)
        for p in POWERS:
            if not (self.power_of[has_power] == p).any():
                H[k + p - 1, k + p - 1] += 1.0

        def nuisance_step(step, mu):
            """The nuisances' damped Gauss–Newton step given the outer ``step``."""
            out = np.zeros((self.n, 2))
            for i, (r, jn, jo, _) in enumerate(parts):
                m = jn.T @ jn
                out[i] = -np.linalg.solve(m + mu * np.diag(np.diag(m)), jn.T @ (r + jo @ step))
            return out

        return H, g, nuisance_step

    def record_costs(self, z, data) -> np.ndarray:
        """(N,) each record's share of the objective: its robust data term and its priors."""
        _, lam, delta, logv = self.split(z)
        sq = (data**2).sum(1) / self.sig_pos**2
        return (CAUCHY**2 * np.log1p(sq / CAUCHY**2) + (delta / self.sig_a) ** 2
                + ((logv - self.centres(lam)) / self.sig_l) ** 2)  # fmt: skip

    def polish(self, z, iterations: int = POLISH_ITERATIONS):
        """Every record's nuisances by Gauss–Newton steps with the outer unknowns held (three
        shots a record a step), a record keeping a step only where it lowers its cost."""
        z = z.copy()
        k, n = self.k, self.n
        data, da, dl, keys = self.evaluate(z)
        for _ in range(iterations):
            w = self.residuals(z, data)[0]
            trial = z.copy()
            for i in range(n):
                r, jn, _ = self._record_system(i, z, data, da, dl, np.zeros((n, 4, k)), w)
                step = -np.linalg.solve(jn.T @ jn + 1e-12 * np.eye(2), jn.T @ r)
                trial[k + 3 + i] += step[0]
                trial[k + 3 + n + i] += step[1]
            new = self.evaluate(trial)
            better = self.record_costs(trial, new[0]) < self.record_costs(z, data)
            if not better.any():
                break
            for part, fresh in zip((data, da, dl), new[:3], strict=True):
                part[better] = fresh[better]
            keys = [b if ok else a for a, b, ok in zip(keys, new[3], better, strict=True)]
            idx = np.flatnonzero(better)
            z[k + 3 + idx] = trial[k + 3 + idx]
            z[k + 3 + n + idx] = trial[k + 3 + n + idx]
        return z, (data, da, dl, keys)

    def cost(self, z, data) -> float:
        return self.residuals(z, data)[-1]

    def _bounded_step(self, z, H, g, mu) -> np.ndarray:
        """The damped Gauss–Newton step of the outer unknowns; a constant the step would push
        past its bound is held there and the step solved again without it (an active set)."""
        k = self.k
        free = np.ones(k + 3, bool)
        free[:k] = self.active
        step = np.zeros(k + 3)
        for _ in range(k + 1):
            Hf = H[np.ix_(free, free)]
            step[:] = 0.0
            step[free] = np.linalg.solve(Hf + mu * np.diag(np.diag(Hf)) + 1e-9 * np.eye(len(Hf)),
                                         -g[free])  # fmt: skip
            out = free[:k] & ((z[:k] + step[:k] < self.lo) | (z[:k] + step[:k] > self.hi))
            if not out.any():
                break
            free[:k] &= ~out
        step[:k] = np.clip(z[:k] + step[:k], self.lo, self.hi) - z[:k]
        return step

    def solve(self, z, iterations: int):
        k, n = self.k, self.n
        data, da, dl, keys = self.evaluate(z)
        cost = self.cost(z, data)
        mu = 1e-2
        jac = self.constant_jacobian(z, data, keys)
        H, g, nuisance_step = self.reduced_system(z, data, da, dl, jac)
        for it in range(iterations):
            accepted = False
            for _ in range(LM_TRIES):
                step = self._bounded_step(z, H, g, mu)
                dn = nuisance_step(step, mu)
                z_new = z.copy()
                z_new[: k + 3] += step
                z_new[k + 3 : k + 3 + n] += dn[:, 0]
                z_new[k + 3 + n :] += dn[:, 1]
                z_new, new = self.polish(self.refine(z_new, ZOOM[-1:]))
                # A record whose cost jumped crossed an outcome's edge (a ball now dropping, a
                # contact missed): its aim and speed are searched again from wider grids.
                jumped = np.flatnonzero(self.record_costs(z_new, new[0]) - self.record_costs(
                    z, data) > JUMP_COST)  # fmt: skip
                if len(jumped):
                    z_new, new = self.polish(self.refine(z_new, ZOOM, only=jumped))
                new_cost = self.cost(z_new, new[0])
                if new_cost < cost:
                    z, (data, da, dl, keys), cost = z_new, new, new_cost
                    mu = max(mu / 3, 1e-6)
                    accepted = True
                    break
                mu *= 5
            if not accepted:
                break
            norm = np.sqrt((data**2).sum(1))
            self.say(f"    iteration {it + 1} (damping {mu:.2g}): objective {cost:.1f}, "
                     "record residual median "
                     f"{1e3 * np.median(norm):.1f} mm, constants "
                     + " ".join(f"{v:.4g}" for v in self.c0 + self.ps * z[:k]))  # fmt: skip
            jac = self.constant_jacobian(z, data, keys)
            H, g, nuisance_step = self.reduced_system(z, data, da, dl, jac)
        return z, data, jac, H

    def update_sigmas(self, z, data) -> None:
        _, lam, delta, logv = self.split(z)
        centre = self.centres(lam)
        # EM: the spread of the fitted offsets plus their own uncertainty (else the prior
        # shrinks them, the next round's prior is narrower, and the σ's collapse).
        self.sig_a = max(math.sqrt(np.mean(delta**2 + self.post_var[:, 0])), MIN_SIGMA[0])
        by_power = np.isnan(self.anchor)  # a known speed says nothing of the robot's spread
        if by_power.any():
            self.sig_v = max(math.sqrt(np.mean(((logv - centre) ** 2 + self.post_var[:, 1])[
                by_power])), MIN_SIGMA[1])  # fmt: skip
        # Robust: a record's residual norm is σ_pos · χ with 2 degrees of freedom (4 residuals,
        # 2 taken by its nuisances), whose median is σ_pos √(2 ln 2).
        scale = np.median(np.sqrt((data**2).sum(1))) / math.sqrt(2 * math.log(2))
        self.sig_pos = max(float(scale), MIN_SIGMA[2])


def fit(records: list[ShotRecord], params: Params | None = None, say=None,
        rounds=ROUNDS, seed: int = 0, search: bool = True) -> FitResult:  # fmt: skip
    """Fit :data:`CONSTANTS`, the power speeds and the noise to ``records`` from ``params``
    (``search=False``: no global search, for a start known to be close)."""
    t0 = time.perf_counter()
    params = params or Params()
    say = say or (lambda *a: None)
    _check_enough(records)
    obs = _prepare(records)
    consts = available(params)
    prob = _Problem(obs, params, consts, say)
    u0 = np.zeros(prob.k)
    if search:
        say(f"  global search: {len(SEARCH_STEPS)} sweeps over {prob.k} constants")
        prob.sig_pos = SEARCH_SIGMA_POS
        u0 = prob.global_search(np.random.default_rng(seed))
        prob.sig_pos = START_SIGMA_POS
    say(f"  start: a grid of up to {(len(SCAN_ANGLES) + len(SCAN_IMPLIED)) * len(SCAN_SPEEDS)} "
        f"shots for each of {len(obs)} records")  # fmt: skip
    delta, logv = prob.scan(u0)
    lam = prob.power_logs(logv)
    z = np.concatenate([u0, lam, delta, logv])
    A = None
    for r, iterations in enumerate(rounds):
        z = prob.polish(prob.refine(z, ZOOM if r == 0 else ZOOM[1:]))[0]
        if r == 0:  # the power speeds from the refined shots, not the coarse grid's
            z[prob.k : prob.k + 3] = prob.power_logs(prob.split(z)[3])
        say(f"  round {r + 1}: σ_aim {math.degrees(prob.sig_a):.3f}°, σ_speed "
            f"{100 * prob.sig_v:.2f} %, σ_pos {1e3 * prob.sig_pos:.1f} mm, "
            f"{int(prob.active.sum())} constants")  # fmt: skip
        z, data, jac, A = prob.solve(z, iterations)
        prob.update_sigmas(z, data)
        if r == 0:
            _drop_unobserved(prob, A)
            z[: prob.k] *= prob.active
    # The final curvature with the final σ's.
    data, da, dl, keys = prob.evaluate(z)
    jac = prob.constant_jacobian(z, data, keys)
    A, _, _ = prob.reduced_system(z, data, da, dl, jac)
    sd = np.maximum(_sigmas(A), _sandwich_sigmas(A, prob.grads))
    return _result(prob, z, data, jac, sd, records, params, t0)


def _drop_unobserved(prob: _Problem, A) -> None:
    """Leave out, one at a time, the constant known worst while its uncertainty (given the ones
    already left out) is above ``OBSERVED`` prior σ: of a degenerate pair, one is kept."""
    while prob.active.any():
        keep = np.concatenate([prob.active, np.ones(len(A) - prob.k, bool)])
        sd = np.full(prob.k, -1.0)
        sd[prob.active] = _sigmas(A[np.ix_(keep, keep)])[: int(prob.active.sum())]
        j = int(np.argmax(sd))
        if sd[j] <= OBSERVED:
            return
        prob.say(f"    {prob.consts[j].path}: ±{sd[j]:.2f} prior σ, unobserved: kept")
        prob.active[j] = False


def _sandwich_sigmas(A, grads) -> np.ndarray:
    """The robust (sandwich) uncertainty ``A⁻¹ B A⁻¹``, ``B`` the records' gradient scatter: it
    holds where the residuals are not the Gaussian noise the curvature assumes."""
    try:
        inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(A)
    cov = inv @ (grads.T @ grads) @ inv
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def _sigmas(A) -> np.ndarray:
    try:
        cov = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(A)
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def _check_enough(records) -> None:
    n = len(records)
    if n < MIN_RECORDS:
        raise BadInput(
            f"only {n} usable shot record(s); a fit needs at least {MIN_RECORDS}",
            hint=f"record ≥ {MIN_RECORDS - n} more shots (the robot's own shots of every power, "
            "some that hit a ball and some that rebound off a cushion), then calibrate again",
        )


def _result(prob: _Problem, z, data, jac, sd, records, params: Params, t0) -> FitResult:
    u, lam, delta, logv = prob.split(z)
    k = prob.k
    vals = prob.c0 + prob.ps * np.clip(u, prob.lo, prob.hi)
    messages = []
    constants = {}
    # How many shots observe each constant so far: those whose residuals it moves.
    moves = (np.abs(jac) * prob.ps[None, None, :]).max(axis=1) > 0.2 * prob.sig_pos
    for j, c in enumerate(prob.consts):
        rel = sd[j] * c.prior_sigma / max(abs(vals[j]), c.prior_sigma)
        observed = bool(prob.active[j])
        constants[c.path] = {"value": float(vals[j]), "sigma": float(sd[j] * c.prior_sigma),
                             "start": float(prob.c0[j]), "observed": observed,
                             "prior_sigma": c.prior_sigma}  # fmt: skip
        n_obs = int(moves[:, j].sum())
        if not observed:
            messages.append(f"{c.path} is unobserved (kept at {prob.c0[j]:.4g}): record ≥ "
                            f"{_more(n_obs, None)} {c.observed_by}")  # fmt: skip
        elif rel > TARGET_REL:
            messages.append(f"{c.path} is known to ±{100 * rel:.1f} %: about "
                            f"{_more(n_obs, rel)} more {c.observed_by} would bring it to "
                            f"±{100 * TARGET_REL:.0f} %")  # fmt: skip
    powers = []
    for p in POWERS:
        n_p = int(((prob.power_of == p) & np.isnan(prob.anchor)).sum())
        v = float(math.exp(lam[p - 1]))
        observed = n_p >= MIN_PER_POWER
        start_v = float(params.powers.speeds[p - 1])
        powers.append({"value": v if observed else start_v, "sigma": float(v * sd[k + p - 1]),
                       "start": start_v, "records": n_p, "observed": observed})  # fmt: skip
        if not observed:
            messages.append(f"power {p} speed is unobserved ({n_p} records): record ≥ "
                            f"{MIN_PER_POWER - n_p} more shots of power {p}")  # fmt: skip
    n = prob.n
    fitted = with_constants(params, {c: constants[c]["value"] for c in constants})
    fitted = dataclasses.replace(fitted, powers=dataclasses.replace(
        fitted.powers, speeds=tuple(p["value"] for p in powers)))  # fmt: skip
    offsets = np.stack([delta, logv - np.log([nominal_speed(o, fitted) for o in prob.obs])], 1)
    model_rel = _model_error(prob, fitted, z, data, jac)
    noise = {
        "angle_deg": {"value": math.degrees(prob.sig_a),
                      "sigma": math.degrees(prob.sig_a) / math.sqrt(2 * n),
                      "start": params.noise.angle_deg},
        "speed_rel": {"value": prob.sig_v, "sigma": prob.sig_v / math.sqrt(2 * n),
                      "start": params.noise.speed_rel},
        "model_rel": {"value": model_rel, "sigma": math.nan, "start": params.noise.model_rel},
    }  # fmt: skip
    s = (data**2).sum(1) / prob.sig_pos**2
    outliers = np.flatnonzero(s > (2 * CAUCHY) ** 2)
    if len(outliers) > 0.25 * n:
        worst = [prob.obs[i].rec.source for i in outliers[np.argsort(-s[outliers])][:5]]
        messages.append(f"{len(outliers)} of {n} records contradict the fit (residual over "
                        f"{2 * CAUCHY:.0f} σ; worst {', '.join(worst)}): recorded on another "
                        "table, balls moved by hand, or a model this table does not follow")
    before = residual_table(records, params)
    after = residual_table(records, fitted)
    at_shots = residual_table(records, fitted, offsets)
    return FitResult(
        constants=constants, powers=powers, noise=noise, sigma_pos=prob.sig_pos,
        residuals_before=before, residuals_after=after, residuals_fitted_shots=at_shots,
        messages=messages, records=n, seconds=time.perf_counter() - t0,
        simulated_shots=prob.shots, offsets=offsets,
    )  # fmt: skip


def _more(n_obs: int, rel: float | None) -> int:
    """Shots of the observing kind to reach ``TARGET_REL`` (uncertainty ∝ 1/√shots)."""
    if rel is None or n_obs == 0:
        return 10
    return max(1, math.ceil(n_obs * ((rel / TARGET_REL) ** 2 - 1)))


def _noisy(balls, sigma: float, rng, params: Params):
    """``balls`` each moved by σ ``sigma`` per axis, or None where two would overlap."""
    out = balls + sigma * rng.standard_normal(balls.shape)
    p = out[~np.isnan(out[:, 0])]
    d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(p))
    return out if d.min() > 2 * params.ball.radius else None


def _model_error(prob: _Problem, fitted: Params, z, data, jac) -> float:
    """Relative σ of the constants that explains the residual spread beyond the table-state
    noise's (``noise.position``: each record's shot simulated from a few noisy table states)."""
    from physics import simulate

    _, _, delta, logv = prob.split(z)
    rng = np.random.default_rng(0)
    sigma = fitted.noise.position
    floor = np.zeros(prob.n)
    for i, o in enumerate(prob.obs):
        spread = []
        for _ in range(VISION_SAMPLES if sigma > 0 else 0):
            table = _noisy(o.rec.before, sigma, rng, fitted)
            if table is None:
                continue
            sim = simulate(table, [o.angle + delta[i]], [math.exp(logv[i])], fitted)
            prob.shots += 1
            res, _ = _features(sim, o, prob.pockets)
            spread.append(((res[0] - data[i]) ** 2).sum())
        floor[i] = (np.mean(spread) if spread else 0.0) + 4 * sigma**2
    # Sensitivity of each record's residuals to all constants scaled by 1 + ε (d/dε).
    vals = prob.c0 + prob.ps * np.clip(prob.split(z)[0], prob.lo, prob.hi)
    sens = ((jac * (vals / prob.ps)[None, None, :]).sum(axis=2) ** 2).sum(axis=1)
    ok = (data**2).sum(1) < (2 * CAUCHY * prob.sig_pos) ** 2  # outliers say nothing here
    excess = ((data**2).sum(1) - floor)[ok].sum()
    return float(math.sqrt(max(excess, 0.0) / max(sens[ok].sum(), 1e-12)))


# ---------------------------------------------------------------- the command


def register(p) -> None:
    """Options of ``poolbot calibrate`` (``p``: its argparse parser)."""
    from app.cli import add_common

    p.add_argument("records", nargs="+", metavar="RECORDS.jsonl", help="shot record files")
    p.add_argument("-o", "--output", metavar="FILE", help="write the fitted parameters file")
    p.add_argument("--no-screen", action="store_true",
                   help="keep records whose after state cannot be the shot's outcome")
    add_common(p)
    p.set_defaults(func=main)


def screen(records: list[ShotRecord], params: Params) -> tuple[list[ShotRecord], list[str]]:
    """Records whose after state can be their shot's outcome, and why the others were left out."""
    from physics.records import outcome_problem

    kept, left = [], []
    for r in records:
        why = outcome_problem(r, params)
        if why is None:
            kept.append(r)
        else:
            left.append(f"{r.source}: left out: {why}")
    return kept, left


def main(args) -> int:
    from app.cli import load_params

    params = load_params(args)
    say = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
    records, problems = read_records(args.records, params)
    for line in problems:
        print(line, file=sys.stderr)
    left: list[str] = []
    if not args.no_screen:
        records, left = screen(records, params)
        for line in left:
            print(line, file=sys.stderr)
    say(f"poolbot calibrate: {len(records)} usable records ({len(problems)} bad lines, "
        f"{len(left)} left out) from {len(args.records)} file(s)")  # fmt: skip
    result = fit(records, params, say=say)
    if args.json:
        out = result.to_json()
        out.update({"bad_lines": problems, "left_out": left})
        json.dump(plain(out), sys.stdout, allow_nan=False)
        print()
    else:
        print(report(result))
    if args.output:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(result.to_toml())
        Params.load(args.output)  # what we wrote must load
        say(f"wrote {args.output}")
    return 0


def report(result: FitResult) -> str:
    """The fitted values, their uncertainties and starting values, and the residual tables."""
    lines = [f"{'constant':34s} {'start':>9s} {'fitted':>9s} {'± 1σ':>9s}"]
    for path, c in result.constants.items():
        note = "" if c["observed"] else "  unobserved: kept"
        lines.append(f"{path:34s} {c['start']:9.4g} {c['value']:9.4g} {c['sigma']:9.2g}{note}")
    for p, c in zip(POWERS, result.powers, strict=True):
        note = f"  ({c['records']} records)" + ("" if c["observed"] else " unobserved: kept")
        lines.append(f"{f'powers.speeds[{p - 1}] (m/s)':34s} {c['start']:9.4g} "
                     f"{c['value']:9.4g} {c['sigma']:9.2g}{note}")  # fmt: skip
    for key, c in result.noise.items():
        sigma = "" if math.isnan(c["sigma"]) else f"{c['sigma']:9.2g}"
        lines.append(f"{'noise.' + key:34s} {c['start']:9.4g} {c['value']:9.4g} {sigma:>9s}")
    lines.append("")
    lines.append(f"{'residuals':34s} {'before':>9s} {'after':>9s} {'shots fit':>9s}")
    b, a, s = result.residuals_before, result.residuals_after, result.residuals_fitted_shots
    rows = [("cue ball rest, median mm", "cue_rest_mm_median", 1, "{:9.1f}"),
            ("cue ball rest, RMS mm", "cue_rest_mm_rms", 1, "{:9.1f}"),
            ("first object ball rest, median mm", "object_rest_mm_median", 1, "{:9.1f}"),
            ("first object ball rest, RMS mm", "object_rest_mm_rms", 1, "{:9.1f}"),
            ("first contact agrees, %", "first_contact_agree", 100, "{:9.1f}"),
            ("balls dropped agree, %", "pocketed_agree", 100, "{:9.1f}")]  # fmt: skip
    for label, key, scale, fmt in rows:
        lines.append(f"{label:34s} " + " ".join(fmt.format(scale * t[key]) for t in (b, a, s)))
    lines.append("  (before: the starting values, shots as sent; after: the fitted values, shots "
                 "as sent; shots fit: each shot's own fitted aim and speed)")  # fmt: skip
    lines.append(f"{result.records} records, {result.simulated_shots} shots simulated, "
                 f"{result.seconds:.1f} s")  # fmt: skip
    lines += [f"note: {m}" for m in result.messages]
    return "\n".join(lines)
