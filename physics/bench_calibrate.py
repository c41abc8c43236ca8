"""``poolbot bench calibrate``: recover known constants from shot records poolbot simulated.

Draws a table (``--seed``) with every fitted constant inside the issue's realistic ranges
(:data:`TRUE_RANGES`; each power's speed 0.85–1.15 × the default), plays ``--records`` shots on
it with poolbot's own simulator — random layouts of 2–6 balls, each shot aimed at a ball with a
random cut (or, one in ``1 / CUSHION_SHARE``, anywhere), feasible for the robot, executed with
the noise model (aim σ, speed σ) and seen through the table-state noise (``noise.position`` on
every ball before and after) — and fits them from the defaults with :func:`physics.calibrate.fit`.
``--known-speed K``: K of the records carry their launch speed, which fixes the scale that rest
positions cannot tell (see physics/calibrate/__init__.py); with 0 the scale-free combinations
(``μ_s/μ_r``, ``v_p/√μ_r``) are compared instead. Prints recovered against true for every
constant, its error, the fit's 1 σ and the profile test's rises (physics.calibrate.observe), and
the fit time with the machine's load. The target (every observable constant within 3 %) is
counted over the figures these records observe to ±3 % at 95 % (both of observe's conditions);
the others are named with their errors, "not observed to ±3 % by these records".

``--world pooltool``: the recorded shots are played by pooltool (physics.worlds.PooltoolWorld,
``--pooltool PYTHON``, default :data:`POOLTOOL_PYTHON`) on a table with the drawn constants —
a table whose physics poolbot's model only approximates. With ``--racks R`` the planner then
plays R racks there (practice, from the same breaks) with the defaults and with the fitted file,
and both are printed: pots per attempt, the predicted chance, balls per visit.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np

from physics.errors import BadInput
from physics.params import Params
from physics.records import ShotRecord

TRUE_RANGES = {
    "physics.sliding_friction": (0.15, 0.25),
    "physics.rolling_friction": (0.007, 0.015),
    "physics.restitution_ball": (0.9, 0.97),
    "physics.restitution_cushion": (0.75, 0.95),
    "physics.cushion_friction": (0.1, 0.3),  # the seed model's cushion friction ...
    "physics.nose_friction": (0.1, 0.3),  # ... and the realistic model's (pooltool's f_c)
}
SPEED_RANGE = (0.85, 1.15)  # × the default speed of each power
CUSHION_SHARE = 0.25  # shots sent anywhere (mostly into cushions), not at a ball
TARGET_SECONDS = 60.0  # for 100 records on the 2-core CPU
POOLTOOL_PYTHON = "/work/.venv-pooltool/bin/python"  # shared/tools/install-pooltool's


def register(p) -> None:
    p.add_argument("--records", type=int, default=100, help="shots recorded (default 100)")
    p.add_argument("--known-speed", type=int, default=10, metavar="K",
                   help="records that carry their launch speed (default 10)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="table and shots seed (default 0)")
    p.add_argument("--search", action="store_true",
                   help="start the fit with the global search of the constants (default: from "
                   "the defaults, which lie inside the drawn ranges)")  # fmt: skip
    p.add_argument("--world", choices=("poolbot", "pooltool"), default="poolbot",
                   help="who plays the recorded shots (default poolbot's own simulator)")
    p.add_argument("--pooltool", metavar="PYTHON", default=POOLTOOL_PYTHON,
                   help=f"pooltool's interpreter for --world pooltool (default {POOLTOOL_PYTHON})")
    p.add_argument("--racks", type=int, default=0, metavar="R",
                   help="then play R racks with the defaults and with the fitted file (default 0)")
    p.add_argument("--curve", metavar="N,N,…", default=None,
                   help="the learning curve: on each of --tables drawn tables, fit from the first "
                   "N records for each N (0: the defaults) and play --racks racks with each "
                   "(for example 0,25,50,100)")
    p.add_argument("--tables", type=int, default=5,
                   help="drawn tables of the curve, seeds --seed … (default 5)")
    # fmt: skip


def draw_truth(params: Params, rng: np.random.Generator) -> Params:
    """A table with every fitted constant drawn in :data:`TRUE_RANGES` (those of its collision
    model; the others of the model keep their defaults)."""
    from physics.calibrate import available, with_constants

    fitted = {c.path for c in available(params)}
    values = {k: rng.uniform(*r) for k, r in TRUE_RANGES.items() if k in fitted}
    true = with_constants(params, values)
    speeds = tuple(v * rng.uniform(*SPEED_RANGE) for v in params.powers.speeds)
    return true.with_values({"powers": {"speeds": list(speeds)}})


def random_aim(balls: np.ndarray, rng, params: Params) -> float:
    """A shot at a random object ball with a random cut (a quarter of them anywhere)."""
    present = np.flatnonzero(~np.isnan(balls[1:, 0])) + 1
    if rng.random() < CUSHION_SHARE or not len(present):
        return float(rng.uniform(0, 2 * math.pi))
    target = balls[rng.choice(present)]
    d = target - balls[0]
    dist = float(np.hypot(*d))
    b = rng.uniform(-0.85, 0.85) * 2 * params.ball.radius  # lateral offset of the contact
    return float((math.atan2(d[1], d[0]) + math.asin(min(abs(b) / dist, 1.0)) * np.sign(b))
                 % (2 * math.pi))  # fmt: skip


def simulated_records(n: int, truth: Params, rng: np.random.Generator, known_speed: int = 0,
                      balls=(2, 6), world=None) -> list[ShotRecord]:  # fmt: skip
    """``n`` records of shots played on ``truth`` (see the module). ``world(balls, angle,
    speed) -> (16, 2)`` rest positions is the table the shots are really played on (default
    poolbot's simulator with ``truth``; a pooltool table slots in here)."""
    from physics import robot, simulate
    from physics.layouts import random_layout

    if world is None:
        def world(layout, angle, speed):
            return simulate(layout, [angle], [speed], truth).final[0]

    noise = truth.noise
    out: list[ShotRecord] = []
    while len(out) < n:
        layout = random_layout(truth, rng, int(rng.integers(balls[0], balls[1] + 1)))
        for _ in range(20):
            angle = random_aim(layout, rng, truth)
            if robot.feasible(layout, np.array([angle]), truth)[0]:
                break
        else:
            continue
        power = int(rng.integers(1, 4))
        sent = angle + math.radians(noise.angle_deg) * rng.standard_normal()
        speed = truth.power_speed(power) * (1 + noise.speed_rel * rng.standard_normal())
        final = world(layout, sent, speed)
        seen = lambda s: s + noise.position * rng.standard_normal(s.shape)  # noqa: E731
        out.append(ShotRecord(
            before=seen(layout), angle=angle, power=power, after=seen(final),
            speed=speed if len(out) < known_speed else None, source=f"simulated:{len(out) + 1}",
            extra={"executed_angle": sent, "executed_speed": speed},
        ))  # fmt: skip
    return out


def compare(result, truth: Params) -> list[dict]:
    """Recovered against true for every fitted figure: ``{"name", "true", "fitted", "error"}``
    (relative error; scale-free combinations where rolling friction was unobserved)."""
    from physics.calibrate import value

    consts = result.constants
    anchored = consts.get("physics.rolling_friction", {}).get("observed", False)
    mu_r_fit = consts["physics.rolling_friction"]["value"]
    mu_r_true = value(truth, "physics.rolling_friction")
    rows = []

    def row(name, true, fitted, c=None, sigma=math.nan):
        err = (fitted - true) / true if true else fitted - true
        rows.append({"name": name, "true": true, "fitted": fitted, "error": err,
                     "observed": True if c is None else c["observed"],
                     "to_target": True if c is None else c.get("to_target", c["observed"]),
                     "profile_rise": None if c is None else c.get("profile_rise"),
                     "sigma_rel": sigma})  # fmt: skip

    for path, c in consts.items():
        true = value(truth, path)
        if not anchored and path == "physics.sliding_friction":
            row("sliding/rolling friction", true / mu_r_true, c["value"] / mu_r_fit, c)
        elif anchored or path != "physics.rolling_friction":
            row(path, true, c["value"], c, c["sigma"] / abs(c["value"]))
    for p, c in enumerate(result.powers, start=1):
        true = truth.power_speed(p)
        if anchored:
            row(f"power {p} speed", true, c["value"], c, c["sigma"] / c["value"])
        else:
            row(f"power {p} speed/√rolling", true / math.sqrt(mu_r_true),
                c["value"] / math.sqrt(mu_r_fit), c)
    row("noise.angle_deg", truth.noise.angle_deg, result.noise["angle_deg"]["value"])
    row("noise.speed_rel", truth.noise.speed_rel, result.noise["speed_rel"]["value"])
    return rows


def main(args) -> int:
    from app.cli import load_params

    if args.records < 1 or not 0 <= args.known_speed <= args.records:
        raise BadInput("--records must be ≥ 1 and 0 ≤ --known-speed ≤ --records",
                       hint="for example --records 100 --known-speed 10")  # fmt: skip
    say = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
    start = load_params(args)
    if args.curve is not None:
        from physics.bench_calibrate_curve import run_curve

        return run_curve(args, say, start)
    rng = np.random.default_rng(args.seed)
    truth = draw_truth(start, rng)
    t = time.perf_counter()
    world = None
    if args.world == "pooltool":
        from physics.worlds import PooltoolWorld

        world = PooltoolWorld(args.pooltool, truth)
    try:
        return _run(args, say, start, truth, rng, world, t)
    finally:
        if world is not None:
            world.close()


def _run(args, say, start: Params, truth: Params, rng, world, t) -> int:
    # The target (every observable constant within 3 %) is the fit's own precision test's.
    from physics.calibrate import TARGET_REL, fit, value

    def play(layout, angle, speed):
        return world.play(layout, [angle], [speed], truth).final[0]

    records = simulated_records(args.records, truth, rng, args.known_speed,
                                world=None if world is None else play)  # fmt: skip
    say(f"poolbot bench calibrate: {len(records)} records played by {args.world} on a drawn "
        f"table (seed "
        f"{args.seed}, {args.known_speed} with a known speed) in {time.perf_counter() - t:.1f} s; "
        "fitting from the defaults")  # fmt: skip
    load = os.getloadavg()
    cpu = time.process_time()
    result = fit(records, start, say=say, search=args.search)
    cpu = time.process_time() - cpu  # every thread of this process: what an idle machine needs
    load_after = os.getloadavg()
    rows = compare(result, truth)
    # The fit's own 1 σ beside each error: an error of several σ is the fit claiming more than
    # the records hold.
    # The profile test's rises (physics.calibrate.observe): the objective with the figure
    # TARGET_REL down and up, 3.84 needed for the records to exclude that at 95 %.
    say(f"{'figure':34s} {'true':>9s} {'fitted':>9s} {'error':>8s}   {'fit ±1σ':>8s}   "
        f"{'rise ∓' + f'{100 * TARGET_REL:.0f}' + ' %':>13s}")  # fmt: skip
    for r in rows:
        flag = "" if r["observed"] else "  (unobserved: start kept)"
        if r["observed"] and not r["to_target"]:
            flag = f"  (not observed to ±{100 * TARGET_REL:.0f} % by these records)"
        sig = "" if math.isnan(r["sigma_rel"]) else f"   ±{100 * r['sigma_rel']:5.2f} %"
        rise = "" if r["profile_rise"] is None else "   " + " / ".join(
            f"{x:5.1f}" for x in r["profile_rise"])  # fmt: skip
        say(f"{r['name']:34s} {r['true']:9.4g} {r['fitted']:9.4g} {100 * r['error']:7.2f} %"
            f"{sig}{rise}{flag}")  # fmt: skip
    say(f"{'noise.model_rel':34s} {0.0:9.4g} {result.noise['model_rel']['value']:9.4g}")
    for path, h in result.held.items():
        say(f"{path:34s} {value(truth, path):9.4g} {h['value']:9.4g}  held (not fitted)")
    # Observable: what these records observe to the target (physics.calibrate.observe: the
    # fit's 95 % interval within it, and a value that far off excluded by the objective).
    figures = [r for r in rows if r["observed"] and not r["name"].startswith("noise.")]
    worst = max((abs(r["error"]) for r in figures if r["to_target"]), default=math.nan)
    loose = [r for r in figures if not r["to_target"]]
    # The noise σ's are spreads of N fitted offsets: their own statistical σ is σ / √(2N) (7 %
    # at 100 records), so they are compared with that, not with the constants' 3 %.
    spread = 1 / math.sqrt(2 * len(records))
    noise_z = max(abs(r["error"]) / spread for r in rows if r["name"].startswith("noise."))
    say(f"fit {result.seconds:.1f} s for {len(records)} records ({result.simulated_shots} shots "
        f"simulated), load average {load[0]:.2f} before / {load_after[0]:.2f} after, "
        f"{os.cpu_count()} CPUs; CPU time {cpu:.1f} s (an idle machine's wall time is at most "
        "this)")  # fmt: skip
    loose_text = ", ".join(f"{r['name']} {100 * r['error']:+.1f} %" for r in loose) or "none"
    say(f"target: every observable constant within {100 * TARGET_REL:.0f} %: "
        f"{'met' if worst <= TARGET_REL else 'not met'} (worst {100 * worst:.2f} % of the "
        f"{len(figures) - len(loose)} observed to ±{100 * TARGET_REL:.0f} % at 95 %; not "
        f"observed to it by these records: {loose_text}; the noise "
        f"σ's within {noise_z:.1f} of their statistical σ, ±{100 * spread:.1f} %); fit ≤ "
        f"{TARGET_SECONDS:.0f} s for 100 records: "
        f"{'met' if result.seconds <= TARGET_SECONDS else 'not met'} (under load)")  # fmt: skip
    for m in result.messages:
        say(f"note: {m}")
    for why in dict.fromkeys(h["why"] for h in result.held.values()):
        say(f"note: {why}")
    racks = {}
    if args.racks > 0:
        fitted = start.with_values(result.fitted_values())
        for label, model in (("defaults", start), ("fitted", fitted)):
            racks[label] = play_racks(args.racks, args.seed, model, truth, world)
            r = racks[label]
            say(f"planner with the {label:8s}: {100 * r['pot_success']:5.1f} % of "
                f"{r['pot_attempts']} pot attempts potted (predicted "
                f"{100 * (r['predicted_pot_success'] or math.nan):5.1f} %), "
                f"{r['balls_per_visit']:.2f} balls per visit, {args.racks} racks on the "
                f"{args.world} table")  # fmt: skip
    if args.json:
        json.dump({"records": len(records), "known_speed": args.known_speed, "seed": args.seed,
                   "figures": rows, "model_rel": result.noise["model_rel"]["value"],
                   "fit_seconds": result.seconds, "fit_cpu_seconds": cpu,
                   "simulated_shots": result.simulated_shots,
                   "load_average": [load[0], load_after[0]], "worst_error": worst,
                   "not_to_target": [r["name"] for r in loose],
                   "messages": result.messages, "world": args.world, "racks": racks},
                  sys.stdout)  # fmt: skip
        print()
    return 0


def play_racks(racks: int, seed: int, model: Params, truth: Params, world,
               player: str = "planner") -> dict:  # fmt: skip
    """``player`` (the planner, practice, or the straight-in ``"baseline"``) over ``racks`` racks
    planned with ``model`` and played on ``truth`` (in ``world``, or poolbot's simulator): its
    ``selfplay.Stats`` figures."""
    from physics import selfplay, worlds

    stats = selfplay.Stats(player)
    ctx = worlds.playing(_Borrowed(world)) if world is not None else _nothing()
    with ctx:
        for k in range(racks):
            start = selfplay.break_rack(truth, np.random.default_rng([seed, k]))
            selfplay.play_rack(start, player, model, np.random.default_rng([seed, k, 1]),
                               stats, table=truth)  # fmt: skip
    return stats.to_json()


class _Borrowed:
    """A world lent to :func:`physics.worlds.playing`, which closes what it is given: the
    bench closes the world itself."""

    def __init__(self, world):
        self.world = world
        self.name = world.name

    def play(self, *a, **kw):
        return self.world.play(*a, **kw)

    def close(self) -> None:
        pass


def _nothing():
    import contextlib

    return contextlib.nullcontext()
