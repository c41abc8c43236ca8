"""The model error left: how far poolbot's physics is from an independent engine's, in the units
of the noise model's ``noise.model_rel``.

``python -m physics.model_error --pooltool PYTHON [--shots N] [--seed S]`` plays the benchmark's
shots (``physics.bench``: random 16-, 8- and 2-ball layouts, every ``1080/N``-th candidate)
with poolbot's model and with pooltool's default models (same table and ball constants), and
measures where the cue ball comes to rest: the distance between the two (median and 90th
percentile, over the shots with at most three collisions, as ``bench physics`` does). Then it
plays the same shots on poolbot tables whose frictions and restitutions are off by a relative
σ (``model_variant``: what ``noise.model_rel = σ`` makes the planner expect) and prints the same
distances for each σ. The σ whose spread matches pooltool's is the model error left, and what
``noise.model_rel`` should be for plans to hold up in pooltool's world.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from physics import bench
from physics.errors import BadInput
from physics.layouts import random_layout
from physics.params import Params

SIGMAS = (0.0025, 0.005, 0.01, 0.02, 0.05)
VARIANTS = 4  # off-model tables per sigma


def _model_variant():
    try:
        from physics.noise import model_variant
    except ImportError:  # before the noise model had its own module
        from physics.planner import model_variant
    return model_variant


def spreads(python: str, shots: int, seed: int, params: Params) -> dict:
    """Cue-ball rest distances: poolbot vs pooltool, and poolbot vs off-model poolbot per σ."""
    import physics

    model_variant = _model_variant()
    rng = np.random.default_rng(seed)
    angles, speeds = bench.candidates()
    step = max(1, len(angles) // max(1, shots))
    pick = np.arange(0, len(angles), step)
    a, v = angles[pick], speeds[pick]
    ref_d: list[float] = []
    off_d: dict[float, list[float]] = {s: [] for s in SIGMAS}
    for n in bench.LAYOUT_SIZES:
        balls = random_layout(params, rng, n)
        ours = physics.simulate(balls, a, v, params)
        ref = bench.run_pooltool(python, balls, a, v, params, "default")
        ok = np.asarray(ref["first_contact"]) != -2
        d = bench.cue_rest_distance(ours.final[:, 0], ref, ok)
        ref_d += d["cue_rest_m"]
        few = ok & (np.asarray(ref["collisions"]) >= 0) & (
            np.asarray(ref["collisions"]) <= bench.FEW_COLLISIONS
        )
        for sigma in SIGMAS:
            for j in range(VARIANTS):
                table = model_variant(params, sigma, np.random.default_rng([seed, n, j]))
                off = physics.simulate(balls, a, v, table)
                dist = np.linalg.norm(off.final[:, 0] - ours.final[:, 0], axis=1)
                off_d[sigma] += [float(x) for x in dist[few & np.isfinite(dist)]]

    def stats(x):
        x = np.asarray(x)
        return {"shots": int(x.size), "median_m": float(np.median(x)),
                "p90_m": float(np.percentile(x, 90))}  # fmt: skip

    out = {"pooltool": stats(ref_d), "sigmas": {s: stats(x) for s, x in off_d.items()}}
    p90 = [out["sigmas"][s]["p90_m"] for s in SIGMAS]
    out["implied_model_rel"] = float(np.interp(out["pooltool"]["p90_m"], p90, SIGMAS,
                                               left=0.0, right=SIGMAS[-1]))  # fmt: skip
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m physics.model_error", description=__doc__)
    ap.add_argument("--pooltool", required=True, metavar="PYTHON")
    ap.add_argument("--shots", type=int, default=120, help="shots per layout (default 120)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    params = Params.load()
    params = params.with_values({"physics": {"sink_speed": 1e3}})  # pooltool has no rattle-out
    try:
        out = spreads(args.pooltool, args.shots, args.seed, params)
    except BadInput as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    p = out["pooltool"]
    print(f"model error left, poolbot model {params.physics.model!r} vs pooltool's default "
          f"models; cue ball at rest, shots with <= {bench.FEW_COLLISIONS} collisions")  # fmt: skip
    print(f"  pooltool:          {p['shots']:5d} shots, apart median {100 * p['median_m']:.2f} cm, "
          f"90th percentile {100 * p['p90_m']:.2f} cm")  # fmt: skip
    for s, d in out["sigmas"].items():
        print(f"  off-model σ {s:6.2%}: {d['shots']:5d} shots, median "
              f"{100 * d['median_m']:.2f} cm, 90th percentile "
              f"{100 * d['p90_m']:.2f} cm")  # fmt: skip
    print(f"  implied noise.model_rel (matching the 90th percentile): "
          f"{out['implied_model_rel']:.2%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
