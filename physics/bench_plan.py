"""``poolbot bench plan``: the full planner (sweep + robustness samples + position play + paths)
on seeded mid-game layouts, timed per stage after a warm-up plan that compiles the simulator.

It also measures the cheap position estimate against the full one: for several cue-ball
positions on one layout, the cheap next-pot chance (``physics.position``) beside the full value
of that position, the best success probability (under the noise model, by simulation) of any
shot the full planner re-simulates from there (position play off). Printed: mean absolute
difference, correlation, and how often the two order a pair of positions the same way (what
position play needs).
"""

from __future__ import annotations

import json
import time

import numpy as np

TARGET_SECONDS = 1.0  # a warm plan on the 2-core CPU: half the 2 s from button to shot frame


def register(parser) -> None:
    parser.add_argument("--layouts", type=int, default=4, help="mid-game layouts to plan")
    parser.add_argument("--seed", type=int, default=0, help="seed of the layouts")
    parser.add_argument(
        "--position-check", type=int, default=8, metavar="N",
        help="cue positions for the cheap-versus-full position estimate (0: skip)",
    )  # fmt: skip


def layouts(n: int, seed: int, params) -> list[np.ndarray]:
    from physics.layouts import mid_game_layout

    rng = np.random.default_rng(seed)
    return [
        mid_game_layout(params, rng, int(rng.integers(2, 7)), int(rng.integers(2, 7)))
        for _ in range(n)
    ]


def position_agreement(balls: np.ndarray, n: int, seed: int, params) -> dict:
    """Cheap versus full next-shot value at ``n`` cue positions on ``balls`` (group solids)."""
    from physics import position
    from physics.layouts import mid_game_layout
    from physics.planner import plan

    rng = np.random.default_rng(seed + 1)
    # Every re-simulated candidate reported, so the full value is the best success of them all.
    no_position = params.with_values(
        {"planner": {"weight_position": 0.0, "alternatives": params.planner.robust_top}}
    )
    cheap, full = [], []
    for _ in range(n):
        state = balls.copy()
        state[0] = np.nan
        spot = mid_game_layout(params, rng, 0, 0, eight=False)[0]
        while np.linalg.norm(state[~np.isnan(state[:, 0])] - spot, axis=1).min() < 0.06:
            spot = mid_game_layout(params, rng, 0, 0, eight=False)[0]
        state[0] = spot
        mask = np.zeros(16, bool)
        mask[[b for b in range(1, 8) if not np.isnan(state[b, 0])] or [8]] = True
        cheap.append(float(position.position_value(state[None], mask[None], params)[0]))
        p = plan(state, "solids", no_position, paths=False)
        full.append(max([p.success_probability] + [a["success_probability"]
                                                    for a in p.alternatives]))  # fmt: skip
    cheap_a, full_a = np.array(cheap), np.array(full)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if full_a[i] != full_a[j]]
    agree = [np.sign(cheap_a[i] - cheap_a[j]) == np.sign(full_a[i] - full_a[j]) for i, j in pairs]
    corr = float(np.corrcoef(cheap_a, full_a)[0, 1]) if n > 2 and cheap_a.std() and full_a.std() \
        else float("nan")  # fmt: skip
    return {
        "positions": n,
        "cheap": cheap,
        "full": full,
        "mean_abs_difference": float(np.abs(cheap_a - full_a).mean()),
        "correlation": corr,
        "pair_order_agreement": float(np.mean(agree)) if agree else float("nan"),
    }


def main(args) -> int:
    from physics.params import Params
    from physics.planner import plan

    params = Params.from_args(args)
    tables = layouts(max(1, args.layouts), args.seed, params)
    t0 = time.perf_counter()
    plan(tables[0], "solids", params)
    warmup = time.perf_counter() - t0
    rows = []
    for k, balls in enumerate(tables):
        p = plan(balls, "solids", params)
        rows.append({
            "layout": k,
            "balls": int((~np.isnan(balls[:, 0])).sum()),
            "candidates": p.counts.get("candidates", 0),
            "robust_candidates": p.counts.get("robust_candidates", 0),
            "samples": p.counts.get("samples", 0) + p.counts.get("confirm_samples", 0),
            "intent": p.intent,
            "timings": p.timings,
            "success_probability": p.success_probability,
            "shot": None if p.shot is None else p.shot.to_json(),
        })  # fmt: skip
    totals = [r["timings"].get("total", 0.0) for r in rows]
    figures = {
        "warmup_seconds": warmup,
        "plans": rows,
        "median_total_seconds": float(np.median(totals)),
        "max_total_seconds": float(np.max(totals)),
        "target_seconds": TARGET_SECONDS,
    }
    if args.position_check > 0:
        figures["position_estimate"] = position_agreement(
            tables[0], args.position_check, args.seed, params
        )
    if args.json:
        print(json.dumps(figures))
        return 0
    c = params.planner
    print(
        f"bench plan: {len(tables)} seeded mid-game layouts (seed {args.seed}), sweep "
        f"{c.angle_step_deg}° × 3 powers + ghost-ball angles, robustness {c.robust_top} × "
        f"{c.robust_samples} samples + {c.robust_safeties} safeties, {c.confirm_top} finalists "
        f"confirmed on {c.confirm_samples} fresh samples"
    )
    print(f"warm-up plan (includes compiling): {warmup:.2f} s")
    stages = ["sweep", "robust", "position", "confirm", "paths", "total"]
    print(f"{'layout':>6} {'balls':>5} {'cands':>6} {'robust':>6} {'samples':>7} "
          + " ".join(f"{s:>8}" for s in stages) + f" {'success':>8}")  # fmt: skip
    for r in rows:
        t = r["timings"]
        print(
            f"{r['layout']:>6} {r['balls']:>5} {r['candidates']:>6} {r['robust_candidates']:>6} "
            f"{r['samples']:>7} "
            + " ".join(f"{t.get(s, 0.0):>7.3f}s" for s in stages)
            + f" {r['success_probability']:>8.0%} {r['intent']}"
        )
    med = figures["median_total_seconds"]
    verdict = "met" if figures["max_total_seconds"] <= TARGET_SECONDS else "NOT met"
    print(f"full plan warm: median {med:.3f} s, max {figures['max_total_seconds']:.3f} s "
          f"(target <= {TARGET_SECONDS:.0f} s: {verdict})")  # fmt: skip
    if "position_estimate" in figures:
        e = figures["position_estimate"]
        print(
            f"position estimate, cheap vs full at {e['positions']} cue positions: mean |diff| "
            f"{e['mean_abs_difference']:.3f}, correlation {e['correlation']:.2f}, "
            f"pairwise order agreement {e['pair_order_agreement']:.0%}"
        )
        print("  cheap: " + " ".join(f"{v:.2f}" for v in e["cheap"]))
        print("  full:  " + " ".join(f"{v:.2f}" for v in e["full"]))
    return 0
