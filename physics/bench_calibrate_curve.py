"""``poolbot bench calibrate --curve 0,25,50,100``: the learning curve on unknown tables.

On each of ``--tables`` drawn tables (seeds ``--seed``, ``--seed + 1``, …; constants drawn in
``bench_calibrate.TRUE_RANGES``, unknown to the fit) the robot records the largest N shots
(played by ``--world``: ``pooltool`` for the issue's unknown tables, default poolbot's own),
then for each N fits from the first N records (N = 0: the defaults, no fit) and plays
``--racks`` racks (practice, the same breaks for every N) planned with what it knows. The
straight-in baseline plays the same racks once a table. Printed: per table and N the pots per
attempt, the planner's predicted chance, balls per visit (× the baseline's) and the largest
error of the fitted constants the records observe and their root mean square (what
``physics.calibrate.result.SYSTEMATIC_REL`` stands for); then the median over the tables per N, with
the issue's targets at the largest N (≥ 85 % potted, prediction within 5 points, ≥ 2× the
baseline's balls per visit, observed constants within 10 %).
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from physics.errors import BadInput
from physics.params import Params

TARGET_POT = 0.85
TARGET_PREDICTION_POINTS = 5.0
TARGET_BASELINE_RATIO = 2.0
TARGET_CONSTANT_REL = 0.10


def parse_sizes(text: str) -> list[int]:
    try:
        sizes = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        sizes = []
    if not sizes or sizes[0] < 0:
        raise BadInput(f"--curve {text!r} is not a list of record counts",
                       hint="for example --curve 0,25,50,100")  # fmt: skip
    return sizes


def run_curve(args, say, start: Params) -> int:
    from physics.bench_calibrate import (
        compare,
        draw_truth,
        play_racks,
        simulated_records,
    )
    from physics.calibrate import MIN_RECORDS, fit

    sizes = parse_sizes(args.curve)
    if 0 < sizes[0] < MIN_RECORDS:
        raise BadInput(f"a fit needs at least {MIN_RECORDS} records, --curve asks {sizes[0]}",
                       hint=f"use 0 (the defaults) or ≥ {MIN_RECORDS}")  # fmt: skip
    racks = max(args.racks, 1)
    world_name = args.world
    rows = []
    say(f"poolbot bench calibrate --curve: {args.tables} drawn tables played by {world_name}, "
        f"N = {', '.join(map(str, sizes))} records ({args.known_speed} with a known speed), "
        f"{racks} racks each")  # fmt: skip
    say(f"{'table':>5s} {'N':>4s} {'pot %':>6s} {'pred %':>6s} {'balls/visit':>11s} "
        f"{'× base':>6s} {'worst const':>11s} {'rms const':>9s} {'fit s':>6s}")  # fmt: skip
    for t in range(args.tables):
        seed = args.seed + t
        rng = np.random.default_rng(seed)
        truth = draw_truth(start, rng)
        world = None
        if world_name == "pooltool":
            from physics.worlds import PooltoolWorld

            world = PooltoolWorld(args.pooltool, truth)
        try:
            def play(layout, angle, speed, world=world, truth=truth):
                return world.play(layout, [angle], [speed], truth).final[0]

            records = simulated_records(sizes[-1], truth, rng, args.known_speed,
                                        world=None if world is None else play)  # fmt: skip
            base = play_racks(racks, seed, start, truth, world, player="baseline")
            for n in sizes:
                model, worst, rms, seconds = start, math.nan, math.nan, 0.0
                if n > 0:
                    result = fit(records[:n], start)
                    model = start.with_values(result.fitted_values())
                    errors = [abs(r["error"]) for r in compare(result, truth)
                              if r["observed"] and not r["name"].startswith("noise.")]
                    worst, seconds = max(errors, default=math.nan), result.seconds
                    if errors:  # what result.SYSTEMATIC_REL stands for
                        rms = math.sqrt(np.mean(np.square(errors)))
                r = play_racks(racks, seed, model, truth, world)
                ratio = r["balls_per_visit"] / max(base["balls_per_visit"], 1e-9)
                row = {"table": seed, "records": n, "pot_success": r["pot_success"],
                       "predicted": r["predicted_pot_success"], "attempts": r["pot_attempts"],
                       "balls_per_visit": r["balls_per_visit"],
                       "baseline_balls_per_visit": base["balls_per_visit"], "ratio": ratio,
                       "worst_constant_error": worst, "rms_constant_error": rms,
                       "fit_seconds": seconds}  # fmt: skip
                rows.append(row)
                say(_line(row))
                sys.stdout.flush()
        finally:
            if world is not None:
                world.close()
    say("median over the tables:")
    summary = {}
    for n in sizes:
        mine = [r for r in rows if r["records"] == n]
        med = {k: _median([r[k] for r in mine])
               for k in ("pot_success", "predicted", "balls_per_visit", "ratio",
                         "worst_constant_error", "rms_constant_error", "fit_seconds")}  # fmt: skip
        med["prediction_points"] = _median([
            abs(r["predicted"] - r["pot_success"]) * 100 if r["predicted"] is not None
            else None for r in mine])  # fmt: skip
        summary[n] = med
        say(_line({"table": "all", "records": n, **med}))
    last = summary[sizes[-1]]
    checks = [
        (f"≥ {100 * TARGET_POT:.0f} % potted", last["pot_success"] >= TARGET_POT),
        (f"prediction within {TARGET_PREDICTION_POINTS:.0f} points",
         last["prediction_points"] <= TARGET_PREDICTION_POINTS),
        (f"≥ {TARGET_BASELINE_RATIO:.0f}× the baseline", last["ratio"] >= TARGET_BASELINE_RATIO),
        (f"observed constants within {100 * TARGET_CONSTANT_REL:.0f} %",
         last["worst_constant_error"] <= TARGET_CONSTANT_REL),
    ]  # fmt: skip
    say(f"targets after {sizes[-1]} records (median of {args.tables} tables, {racks} racks each, "
        f"{time.strftime('%Y-%m-%d')}): " + "; ".join(
            f"{name}: {'met' if ok else 'not met'}" for name, ok in checks))  # fmt: skip
    if args.json:
        json.dump({"rows": rows, "median": {str(k): v for k, v in summary.items()}},
                  sys.stdout, default=float)  # fmt: skip
        print()
    return 0


def _median(values) -> float:
    """The median of the known values (None and NaN left out), NaN when none is."""
    known = [float(v) for v in values if v is not None and not math.isnan(v)]
    return float(np.median(known)) if known else math.nan


def _line(r: dict) -> str:
    pred = r.get("predicted")
    pred_text = f"{100 * pred:6.1f}" if pred is not None and not math.isnan(pred) else "     —"
    worst = r.get("worst_constant_error", math.nan)
    worst_text = "          —" if math.isnan(worst) else f"{100 * worst:10.1f}%"
    rms = r.get("rms_constant_error", math.nan)
    rms_text = "        —" if math.isnan(rms) else f"{100 * rms:8.1f}%"
    return (f"{r['table']!s:>5s} {r['records']:4d} {100 * r['pot_success']:6.1f} {pred_text} "
            f"{r['balls_per_visit']:11.2f} {r['ratio']:6.2f} {worst_text} {rms_text} "
            f"{r.get('fit_seconds', 0.0):6.1f}")  # fmt: skip
