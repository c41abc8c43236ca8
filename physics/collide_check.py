"""Agreement of the realistic collision responses with pooltool's own resolvers, case by case.

``python -m physics.collide_check --pooltool PYTHON [--cases N] [--seed S]`` draws random
collisions (cut angles, speeds 0.1–5 m/s, top/back/side spin up to twice the rolling spin, a
moving or resting object ball; cushion hits at any angle with any spin, a third of them near
head-on without spin, where the cushion model's stick regimes happen; rounded jaws of
pooltool's two default radii), resolves each with :mod:`physics.sim.realistic` and with
pooltool's default models (``physics/pooltool_collide_ref.py`` in pooltool's interpreter), and
prints the largest and median differences of the outgoing velocities (m/s, and as a fraction of
the incoming speed) and spins (as surface speeds ``R·|Δω|``).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np

from physics.errors import BadInput
from physics.params import Params
from physics.sim import realistic as cr

DRIVER = Path(__file__).with_name("pooltool_collide_ref.py")
JAW_RADII = (0.02095, 0.00795)  # pooltool's default corner and side jaw radii, m


def random_cases(n: int, rng: np.random.Generator, R: float) -> list[dict]:
    cases = []
    for i in range(n):
        kind = ("ball_ball", "cushion", "jaw")[i % 3]
        speed = rng.uniform(0.1, 5.0)
        spin = lambda s=speed: (rng.uniform(-2, 2, 3) * s / R).tolist()  # noqa: E731
        if kind == "ball_ball":
            heading = rng.uniform(0, 2 * math.pi)
            cut = rng.uniform(-1.4, 1.4)
            v1 = speed * np.array([math.cos(heading), math.sin(heading)])
            n_ = np.array([math.cos(heading + cut), math.sin(heading + cut)])
            v2 = rng.uniform(-0.5, 0.5, 2) * speed if rng.random() < 0.3 else np.zeros(2)
            if (v1 - v2) @ n_ <= 0:  # the balls must be closing to collide
                v2 = np.zeros(2)
            w2 = spin() if rng.random() < 0.3 else [0.0, 0.0, 0.0]
            cases.append({"kind": kind, "v1": v1.tolist(), "w1": spin(), "v2": v2.tolist(),
                          "w2": w2, "n": n_.tolist()})  # fmt: skip
        else:
            normal_angle = rng.uniform(0, 2 * math.pi)
            n_ = np.array([math.cos(normal_angle), math.sin(normal_angle)])
            # A third near head-on without spin: the stick regimes of the cushion model.
            square = rng.random() < 1 / 3
            incidence = rng.uniform(-0.1, 0.1) if square else rng.uniform(-1.45, 1.45)
            a = normal_angle + math.pi + incidence
            v = speed * np.array([math.cos(a), math.sin(a)])
            w = [0.0, 0.0, 0.0] if square else spin()
            case = {"kind": kind, "v": v.tolist(), "w": w, "n": n_.tolist()}
            if kind == "jaw":
                case["jaw_radius"] = JAW_RADII[int(rng.integers(2))]
            cases.append(case)
    return cases


def request(cases: list[dict], params: Params) -> dict:
    b, ph = params.ball, params.physics
    return {
        "ball": {"R": b.radius, "m": b.mass, "e_b": ph.restitution_ball,
                 "e_c": ph.restitution_cushion, "f_c": ph.nose_friction},
        "nose_height": ph.nose_height, "omega_ratio": ph.cushion_omega_ratio,
        "friction": {"a": ph.ball_friction_a, "b": ph.ball_friction_b, "c": ph.ball_friction_c},
        "cases": cases,
    }  # fmt: skip


def run_pooltool(python: str, req: dict) -> dict:
    try:
        proc = subprocess.run([python, str(DRIVER)], input=json.dumps(req), capture_output=True,
                              text=True, timeout=1800)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BadInput(f"could not run pooltool with {python}: {exc}",
                       hint="pass an interpreter that imports pooltool") from exc  # fmt: skip
    if proc.returncode != 0:
        raise BadInput(f"pooltool failed: {proc.stderr.strip()[-500:]}",
                       hint="check that this interpreter imports pooltool")  # fmt: skip
    return json.loads(proc.stdout)


def ours(cases: list[dict], params: Params) -> list[dict]:
    k = cr.realistic_consts(params)
    bb = jax.jit(lambda *a: cr.ball_ball(k, *a))
    cush = jax.jit(lambda v, w, n: cr.ball_cushion(k, v, w, n))
    jaw = jax.jit(lambda v, w, n, d: cr.ball_cushion(k, v, w, n, reach=d))
    out = []
    for c in cases:
        f = lambda key, c=c: np.asarray(c[key], float)  # noqa: E731
        if c["kind"] == "ball_ball":
            v1, w1, v2, w2 = bb(f("v1"), f("w1"), f("v2"), f("w2"), f("n"))
            out.append({"v1": v1, "w1": w1, "v2": v2, "w2": w2})
        elif c["kind"] == "cushion":
            v, w = cush(f("v"), f("w"), f("n"))
            out.append({"v": v, "w": w})
        else:
            v, w = jaw(f("v"), f("w"), f("n"), params.ball.radius + c["jaw_radius"])
            out.append({"v": v, "w": w})
    return out


def differences(cases, mine, ref, R: float) -> dict:
    """Per kind: velocity and spin differences (absolute, m/s, and relative to the speed in)."""
    rows: dict[str, dict[str, list[float]]] = {}
    errors = 0
    for c, a, b in zip(cases, mine, ref, strict=True):
        if "error" in b:
            errors += 1
            continue
        speed = np.hypot(*c["v1"]) if c["kind"] == "ball_ball" else np.hypot(*c["v"])
        keys = ("v1", "v2") if c["kind"] == "ball_ball" else ("v",)
        dv = max(np.hypot(*(np.asarray(a[key]) - b[key])) for key in keys)
        wkeys = ("w1", "w2") if c["kind"] == "ball_ball" else ("w",)
        dw = max(R * np.linalg.norm(np.asarray(a[key]) - b[key]) for key in wkeys)
        r = rows.setdefault(c["kind"], {"dv": [], "dw": [], "rel": []})
        r["dv"].append(dv)
        r["dw"].append(dw)
        r["rel"].append(max(dv, dw) / speed)
    out = {"pooltool_errors": errors}
    for kind, r in rows.items():
        out[kind] = {
            "cases": len(r["dv"]),
            "dv_max": float(np.max(r["dv"])), "dv_median": float(np.median(r["dv"])),
            "dw_max": float(np.max(r["dw"])), "dw_median": float(np.median(r["dw"])),
            "rel_max": float(np.max(r["rel"])), "rel_median": float(np.median(r["rel"])),
        }  # fmt: skip
    return out


def compare(python: str, n: int, seed: int, params: Params) -> dict:
    cases = random_cases(n, np.random.default_rng(seed), params.ball.radius)
    ref = run_pooltool(python, request(cases, params))
    diff = differences(cases, ours(cases, params), ref["results"], params.ball.radius)
    diff["version"] = ref["version"]
    return diff


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m physics.collide_check", description=__doc__)
    ap.add_argument("--pooltool", required=True, metavar="PYTHON")
    ap.add_argument("--cases", type=int, default=600)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    try:
        diff = compare(args.pooltool, args.cases, args.seed, Params())
    except BadInput as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"realistic collisions vs pooltool {diff['version']} default models, "
          f"{args.cases} random cases (seed {args.seed}); pooltool failed on "
          f"{diff['pooltool_errors']}")  # fmt: skip
    for kind in ("ball_ball", "cushion", "jaw"):
        if kind in diff:
            d = diff[kind]
            print(
                f"  {kind:9s} {d['cases']:4d} cases: |dv| max {d['dv_max']:.2e} median "
                f"{d['dv_median']:.2e} m/s; R|dw| max {d['dw_max']:.2e} median "
                f"{d['dw_median']:.2e} m/s; worst relative to the speed {d['rel_max']:.2e}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
