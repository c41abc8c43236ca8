"""``poolbot bench physics``: simulator speed and agreement with the pooltool reference.

Plays the issue's candidate set — 360 angles × launch speeds 1.0, 2.5, 4.0 m/s = 1080 shots — on
seeded random layouts of 16, 8 and 2 balls, and prints for each: shots per second (warm, best of
``--repeats``), events per shot, and shots stopped by the event guard; then the compile time of the
batch (first call minus a warm call, no persistent cache) and the per-shot median (the wall time of
one shot simulated alone, which is what ``poolbot simulate`` waits for once compiled).

With ``--pooltool PYTHON`` (an interpreter that has pooltool: ``shared/tools/install-pooltool``)
the same shots of each layout also run through pooltool in the same run (``physics/pooltool_ref.py``
in that interpreter) with the same table and ball parameters, and the benchmark prints pooltool's
shots per second, the speed ratio, how often the two agree on the first ball the cue ball touches
and on the balls pocketed (same balls in the same pockets), and how far apart the two cue balls
come to rest (median, shots with at most three collisions), per layout and over all of them.
``--pooltool-models default`` (the default) uses pooltool's default models (ball–ball friction,
Stronge's cushion) against poolbot's ``physics.model``; ``simple`` uses the seed's collisions on
both sides. ``--pooltool-pockets default`` gives pooltool its own pocket table ("7 Ft Showood"
pockets on the L x W bed) and poolbot the same pockets (``POOLTOOL_POCKETS``: its mouths,
facing angles and jaw radii, and the drop lines that best match its pocket circles);
``poolbot`` (the default) builds pooltool's pockets from poolbot's table parameters. For
the comparison poolbot's sink speed is lifted out of the way: pooltool has no rattling out of
fast balls.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from physics.errors import BadInput
from physics.geometry import table_geometry
from physics.layouts import random_layout
from physics.params import Params

ANGLES = 360
SPEEDS = (1.0, 2.5, 4.0)  # m/s
LAYOUT_SIZES = (16, 8, 2)
TARGET_SHOTS_PER_S = 10_000  # 16 balls, the target on the 2-core CPU
TARGET_COMPILE_S = 20.0
SINGLE_SHOTS = 15  # shots timed one at a time for the per-shot median
# The host's parallel throughput, probed before the timings: a fixed pure-Python loop (about
# 0.5 s) in one process, then in two at once. Two real cores finish both in the time of one
# (2x); two hyperthreads of one core, or a host that lends only one core's time, near 1x. The
# bench's queues run one per core, so its rate moves with this factor.
SCALING_LOOP = "import time\nt=time.perf_counter()\ns=0\nfor i in range(10_000_000): s+=i*i\n" \
    "print(time.perf_counter()-t)"
REF_DRIVER = Path(__file__).with_name("pooltool_ref.py")
FEW_COLLISIONS = 3  # cue-ball resting places are compared on shots with at most this many
# pooltool 0.6.0's default pocket table (objects/table/collection.py, "7 Ft Showood") in
# poolbot's table keys. Depths: the drop line halfway between where its pocket circle begins
# on the axis and at the edge of the throat a ball centre can pass (corner: circle r 62 mm,
# 41.7 mm behind the rails' corner point, so 38.7 and 44.7 mm behind the mouth line; side:
# r 64.5 mm, 68.5 mm behind the rail line, so 4 and 16.7 mm).
POOLTOOL_POCKETS = {
    "corner_mouth": 0.118, "side_mouth": 0.137, "corner_facing_angle": 5.3,
    "side_facing_angle": 7.14, "corner_jaw_radius": 0.02095, "side_jaw_radius": 0.00795,
    "corner_depth": 0.0417, "side_depth": 0.0104,
}  # fmt: skip


def register(p) -> None:
    p.add_argument("--seed", type=int, default=0, help="layout seed (default 0)")
    p.add_argument("--repeats", type=int, default=3, help="warm runs per layout, best kept")
    p.add_argument(
        "--pooltool", metavar="PYTHON", help="interpreter with pooltool: compare speed and outcomes"
    )
    p.add_argument(
        "--pooltool-shots", type=int, default=1080, metavar="N",
        help="shots of each layout given to pooltool (default all 1080; every 1080/N-th)",
    )  # fmt: skip
    p.add_argument(
        "--pooltool-models", choices=("simple", "default"), default="default",
        help="pooltool's models: its default ones (default), or simple ones (the seed's "
        "collisions; poolbot then runs physics.model = 'seed' too)",
    )  # fmt: skip
    p.add_argument(
        "--pooltool-pockets", choices=("poolbot", "default"), default="poolbot",
        help="pockets: poolbot's geometry on both sides (default), or pooltool's own pocket "
        "table on both sides",
    )  # fmt: skip


def candidates() -> tuple[np.ndarray, np.ndarray]:
    angles = np.tile(np.arange(ANGLES) * (2 * math.pi / ANGLES), len(SPEEDS))
    speeds = np.repeat(np.array(SPEEDS, float), ANGLES)
    return angles, speeds


def _timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def run_pooltool(python: str, balls, angles, speeds, params: Params, models: str = "simple",
                 pockets: str = "poolbot") -> dict:  # fmt: skip
    """The shots through pooltool's own interpreter: its JSON result (see pooltool_ref.py)."""
    ph = params.physics
    req = {
        "models": models, "pockets": pockets, "nose_height": ph.nose_height,
        "default_models": {"a": ph.ball_friction_a, "b": ph.ball_friction_b,
                           "c": ph.ball_friction_c, "omega_ratio": ph.cushion_omega_ratio},
        "balls": [None if np.isnan(x) else [float(x), float(y)] for x, y in balls],
        "angles": [float(a) for a in angles],
        "speeds": [float(v) for v in speeds],
        "table": dataclasses.asdict(params.table),
        "ball": {"radius": params.ball.radius, "mass": params.ball.mass},
        "physics": {f: getattr(params.physics, f) for f in (
            "sliding_friction", "rolling_friction", "restitution_ball", "restitution_cushion",
            "gravity", "spinning_friction", "nose_friction")},
        # The driver cannot import poolbot: the derived geometry travels with the request.
        "geometry": {"pockets": table_geometry(params).pockets.tolist()},
    }  # fmt: skip
    try:
        proc = subprocess.run(
            [python, str(REF_DRIVER)], input=json.dumps(req), capture_output=True, text=True,
            timeout=3600,
        )  # fmt: skip
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BadInput(
            f"could not run pooltool with {python}: {exc}",
            hint="make one with shared/tools/install-pooltool DIR and pass DIR/bin/python",
        ) from exc
    if proc.returncode != 0:
        raise BadInput(
            f"pooltool failed: {proc.stderr.strip()[-500:]}",
            hint="check that this interpreter imports pooltool (install-pooltool makes one)",
        )
    return json.loads(proc.stdout)


def compare(ours, ref: dict, pick: np.ndarray) -> dict:
    """Agreement of poolbot's shots ``pick`` with pooltool's outcomes of the same shots."""
    first = np.asarray(ref["first_contact"])
    ok = first != -2  # shots pooltool raised on are left out
    fc_same = ours.first_contact[pick] == first
    pot_same = []
    for row, dropped in zip(ours.pocket[pick], ref["pocketed"], strict=True):
        mine = {(b, int(row[b])) for b in range(16) if row[b] >= 0}
        pot_same.append(mine == {(int(b), int(p)) for b, p in dropped})
    pot_same = np.array(pot_same)
    out = {
        "shots": int(ok.sum()),
        "pooltool_errors": int((~ok).sum()),
        "first_contact_agree": float(fc_same[ok].mean()) if ok.any() else math.nan,
        "pocketed_agree": float(pot_same[ok].mean()) if ok.any() else math.nan,
        "both_agree": float((fc_same & pot_same)[ok].mean()) if ok.any() else math.nan,
    }
    if "cue_final" in ref and hasattr(ours, "final"):
        out.update(cue_rest_distance(ours.final[pick, 0], ref, ok))
    return out


def pooled(layouts: dict) -> dict:
    """The pooltool agreement of every layout together (shot-weighted; medians of the medians are
    not medians, so the distances are pooled from the layouts' own shot lists)."""
    entries = [e["pooltool"] for e in layouts.values() if "pooltool" in e]
    shots = sum(e["shots"] for e in entries)
    mean = lambda key: sum(e[key] * e["shots"] for e in entries) / max(shots, 1)  # noqa: E731
    dist = np.concatenate([e.get("cue_rest_m", []) for e in entries] or [[]])
    return {
        "shots": shots, "first_contact_agree": mean("first_contact_agree"),
        "pocketed_agree": mean("pocketed_agree"), "both_agree": mean("both_agree"),
        "few_collision_shots": int(dist.size),
        "cue_rest_median_m": float(np.median(dist)) if dist.size else math.nan,
    }  # fmt: skip


def cue_rest_distance(ours_cue, ref: dict, ok) -> dict:
    """Median distance between the two cue balls' resting places, over the shots pooltool played
    with at most ``FEW_COLLISIONS`` collisions where neither pocketed the cue ball."""
    few = (
        ok
        & (np.asarray(ref["collisions"]) >= 0)
        & (np.asarray(ref["collisions"]) <= FEW_COLLISIONS)
    )
    theirs = np.array([[np.nan, np.nan] if c is None else c for c in ref["cue_final"]], float)
    d = np.linalg.norm(np.asarray(ours_cue, float) - theirs, axis=1)
    use = few & np.isfinite(d)
    return {
        "few_collision_shots": int(use.sum()),
        "cue_rest_median_m": float(np.median(d[use])) if use.any() else math.nan,
        "cue_rest_p90_m": float(np.percentile(d[use], 90)) if use.any() else math.nan,
        "cue_rest_m": [float(x) for x in d[use]],
    }


def core_scaling(processes: int = 2) -> float:
    """How many times one process's work ``processes`` processes do in the same time on this
    machine now (``SCALING_LOOP``): about 2 on two free cores."""
    def run(n: int) -> list[float]:
        procs = [subprocess.Popen([sys.executable, "-c", SCALING_LOOP], stdout=subprocess.PIPE,
                                  text=True) for _ in range(n)]  # fmt: skip
        return [float(p.communicate()[0]) for p in procs]

    one = min(run(1)[0], run(1)[0])
    together = max(run(processes))
    return processes * one / together


def main(args) -> int:
    import physics
    from physics.jaxconfig import disable_compilation_cache

    disable_compilation_cache()  # the compile figure is a compile, not a cache read
    params = Params.from_args(args)
    if args.pooltool:
        # pooltool sinks a ball at any speed: take poolbot's rattle-out out of the comparison.
        params = params.with_values({"physics": {"sink_speed": 1e3}})
        if args.pooltool_models == "simple":  # the seed's collisions on both sides
            params = params.with_values({"physics": {"model": "seed"}})
        if args.pooltool_pockets == "default":  # pooltool's own pockets on both sides
            params = params.with_values({"table": POOLTOOL_POCKETS})
    rng = np.random.default_rng(args.seed)
    angles, speeds = candidates()
    say = (lambda *a: None) if args.json else print
    from physics.simulator import split_devices

    devices = split_devices()
    say(f"poolbot bench physics: {len(angles)} shots ({ANGLES} angles x {SPEEDS} m/s), "
        f"seed {args.seed}, {devices} queue(s) in parallel (one per CPU core), poolbot model "
        f"{getattr(params.physics, 'model', 'seed')!r}"
        + (f"; pooltool models {args.pooltool_models!r}, pockets {args.pooltool_pockets!r}"
           if args.pooltool else ""))  # fmt: skip
    scaling = core_scaling(devices) if devices > 1 else 1.0
    say(f"  this machine now: {devices} processes do {scaling:.2f}x the work of one (two free "
        "cores: about 2x; the queues' rate scales with it)")  # fmt: skip
    report: dict = {"shots": len(angles), "seed": args.seed, "devices": devices, "layouts": {},
                    "core_scaling": scaling}  # fmt: skip
    compile_s = None
    layouts = {n: random_layout(params, rng, n) for n in LAYOUT_SIZES}
    for n, balls in layouts.items():
        _, t_first = _timed(lambda b=balls: physics.simulate(b, angles, speeds, params))
        best = math.inf
        for _ in range(max(1, args.repeats)):
            out, t = _timed(lambda b=balls: physics.simulate(b, angles, speeds, params))
            best = min(best, t)
        if compile_s is None:
            compile_s = max(t_first - best, 0.0)
        entry = {
            "shots_per_s": len(angles) / best,
            "seconds": best,
            "events_median": float(np.median(out.events)),
            "events_max": int(out.events.max()),
            "truncated": int(out.truncated.sum()),
            "pocketed_per_shot": float((out.pocket >= 0).sum() / len(angles)),
        }
        report["layouts"][str(n)] = entry
        say(f"  {n:2d} balls: {entry['shots_per_s']:8.0f} shots/s  ({best:.3f} s), events per "
            f"shot median {entry['events_median']:.0f} max {entry['events_max']}, "
            f"stopped by the guard {entry['truncated']}")  # fmt: skip
        if args.pooltool:
            step = max(1, len(angles) // max(1, args.pooltool_shots))
            pick = np.arange(0, len(angles), step)
            ref = run_pooltool(args.pooltool, balls, angles[pick], speeds[pick], params,
                               args.pooltool_models, args.pooltool_pockets)  # fmt: skip
            agree = compare(out, ref, pick)
            pt_rate = len(pick) / ref["seconds"]
            pt_cpu_rate = len(pick) / max(ref["cpu_seconds"], 1e-9)
            agree.update({
                "pooltool_version": ref["version"], "pooltool_shots_per_s": pt_rate,
                "pooltool_cpu_shots_per_s": pt_cpu_rate,
                "speed_ratio": entry["shots_per_s"] / pt_rate, "models": ref["models"],
            })  # fmt: skip
            entry["pooltool"] = agree
            say(f"      pooltool {ref['version']}: {pt_rate:.0f} shots/s "
                f"({pt_cpu_rate:.0f} per CPU second) on {len(pick)} shots; poolbot "
                f"{agree['speed_ratio']:.1f}x; agree on first contact "
                f"{100 * agree['first_contact_agree']:.1f} %, on balls pocketed "
                f"{100 * agree['pocketed_agree']:.1f} %, both {100 * agree['both_agree']:.1f} %"
                + (f" ({agree['pooltool_errors']} shots pooltool failed on)"
                   if agree["pooltool_errors"] else ""))  # fmt: skip
            if "cue_rest_median_m" in agree:
                say(
                    f"      cue ball at rest {100 * agree['cue_rest_median_m']:.1f} cm apart "
                    f"(median; 90th percentile {100 * agree['cue_rest_p90_m']:.1f} cm) on the "
                    f"{agree['few_collision_shots']} shots with <= {FEW_COLLISIONS} collisions"
                )
    if args.pooltool:
        report["pooltool_total"] = total = pooled(report["layouts"])
        say(f"  all layouts, {total['shots']} shots: first contact "
            f"{100 * total['first_contact_agree']:.1f} %, balls pocketed "
            f"{100 * total['pocketed_agree']:.1f} %, cue ball at rest "
            f"{100 * total['cue_rest_median_m']:.1f} cm apart (median of the "
            f"{total['few_collision_shots']} shots with <= {FEW_COLLISIONS} "
            "collisions)")  # fmt: skip
    balls16 = layouts[16]
    single = []
    physics.simulate(balls16, angles[:1], speeds[:1], params)  # compiles the small queue
    for i in range(SINGLE_SHOTS):
        j = (i * 71) % len(angles)
        _, t = _timed(lambda j=j: physics.simulate(balls16, angles[j : j + 1],
                                                   speeds[j : j + 1], params))  # fmt: skip
        single.append(t)
    report["compile_s"] = compile_s
    report["per_shot_median_s"] = statistics.median(single)
    report["targets"] = {
        "shots_per_s_16": TARGET_SHOTS_PER_S, "compile_s": TARGET_COMPILE_S,
        "met_speed": report["layouts"]["16"]["shots_per_s"] >= TARGET_SHOTS_PER_S,
        "met_compile": compile_s <= TARGET_COMPILE_S,
    }  # fmt: skip
    say(f"  compile (first batch call, no cache): {compile_s:.1f} s")
    say(f"  per-shot median (one shot alone, 16 balls): {1e3 * report['per_shot_median_s']:.1f} ms")
    rate = report["layouts"]["16"]["shots_per_s"]
    say(
        f"  target >= {TARGET_SHOTS_PER_S} shots/s for 16 balls: "
        f"{'met' if rate >= TARGET_SHOTS_PER_S else 'not met'} ({rate:.0f}); compile <= "
        f"{TARGET_COMPILE_S:.0f} s: {'met' if compile_s <= TARGET_COMPILE_S else 'not met'}"
    )
    if args.json:
        json.dump(report, sys.stdout)
        print()
    return 0
