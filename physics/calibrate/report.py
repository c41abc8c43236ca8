"""How well a parameter set predicts the records (the residual table), and the printed report
of a fit: each value with its uncertainty and starting value, the residuals before and after."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from physics.calibrate.batch import TABLE_BUCKETS, simulate_many
from physics.calibrate.constants import POWERS
from physics.calibrate.features import features, nominal_speed, prepare, table_pockets
from physics.calibrate.observe import TARGET_REL
from physics.params import Params
from physics.records import ShotRecord

if TYPE_CHECKING:
    from physics.calibrate.result import FitResult


def residual_table(records: list[ShotRecord], params: Params, offsets=None) -> dict:
    """Prediction error of ``records`` under ``params``: each shot as sent (aim as recorded, the
    power's speed), or with the fitted per-shot ``offsets`` ((N, 2): aim offset rad, log-speed
    offset from the nominal speed). Figures: cue-ball and first-object-ball rest error (median,
    RMS, mm), first contact agreement and balls-dropped agreement (share of records)."""
    obs = prepare(records)
    pockets = table_pockets(params)
    offsets = np.zeros((len(obs), 2)) if offsets is None else np.asarray(offsets, float)
    angles = np.array([o.angle for o in obs]) + offsets[:, 0]
    speeds = np.array([nominal_speed(o, params) for o in obs]) * np.exp(offsets[:, 1])
    cb, ob, fc_ok, pot_ok = [], [], [], []
    chunk = TABLE_BUCKETS[-1]
    for start in range(0, len(obs), chunk):
        part = range(start, min(start + chunk, len(obs)))
        sims = simulate_many(np.stack([obs[i].rec.before for i in part]), [params],
                             np.arange(len(part)), np.zeros(len(part), int), angles[part],
                             speeds[part])  # fmt: skip
        for j, i in enumerate(part):
            o = obs[i]
            res, _ = features(sims.final[j : j + 1], sims.pocket[j : j + 1],
                              sims.first_contact[j : j + 1], o, pockets)  # fmt: skip
            cb.append(np.hypot(*res[0, :2]))
            ob.append(np.hypot(*res[0, 2:]))
            f = int(sims.first_contact[j])
            movers = set(np.flatnonzero(o.moved[1:]) + 1)
            fc_ok.append(f in movers if f >= 1 else not movers)
            pot_ok.append(frozenset(np.flatnonzero(sims.pocket[j] >= 0)) == o.pocketed)
    cb, ob = np.array(cb) * 1e3, np.array(ob) * 1e3
    return {
        "records": len(obs),
        "cue_rest_mm_median": float(np.median(cb)), "cue_rest_mm_rms": float(_rms(cb)),
        "object_rest_mm_median": float(np.median(ob)), "object_rest_mm_rms": float(_rms(ob)),
        "first_contact_agree": float(np.mean(fc_ok)), "pocketed_agree": float(np.mean(pot_ok)),
    }  # fmt: skip


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def report(result: FitResult) -> str:
    """The fitted values, their uncertainties and starting values, and the residual tables."""
    lines = [f"{'constant':34s} {'start':>9s} {'fitted':>9s} {'± 1σ':>9s}"]
    for path, c in result.constants.items():
        note = "" if c["observed"] else "  not observed by these shots: start kept"
        if c["observed"] and not c.get("to_target", True):
            note = f"  not observed to ±{100 * TARGET_REL:.0f} % by these records (see note)"
        lines.append(f"{path:34s} {c['start']:9.4g} {c['value']:9.4g} {c['sigma']:9.2g}{note}")
    for path, h in result.held.items():
        lines.append(f"{path:34s} {h['value']:9.4g} {h['value']:9.4g} {'held':>9s}  (see note)")
    for p, c in zip(POWERS, result.powers, strict=True):
        note = f"  ({c['records']} records)" + ("" if c["observed"] else " unobserved: kept")
        if c["observed"] and not c.get("to_target", True):
            note += f" not observed to ±{100 * TARGET_REL:.0f} % by these records (see note)"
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
                 f"{result.seconds:.1f} s ({result.simulation_calls} batches)")  # fmt: skip
    lines += [f"note: {m}" for m in result.messages]
    lines += [f"note: {why}" for why in dict.fromkeys(h["why"] for h in result.held.values())]
    return "\n".join(lines)
