"""Reference driver: single collisions resolved by pooltool's own default collision models.

Run by pooltool's interpreter (standard library, numpy and pooltool only)::

    PYTHON physics/pooltool_collide_ref.py < cases.json > results.json

Request: ``{"ball": {"R", "m", "e_b", "e_c", "f_c"}, "nose_height": h, "friction": {"a", "b",
"c"}, "omega_ratio": r, "cases": [...]}``; each case is ``{"kind": "ball_ball", "v1", "w1", "v2",
"w2", "n"}`` (n from ball 1 to ball 2) or ``{"kind": "cushion", "v", "w", "n"}`` (n the
cushion's inward normal) or ``{"kind": "jaw", "v", "w", "n", "jaw_radius"}`` (n from the jaw's
centre to the ball), velocities (2,) m/s and spins (3,) rad/s in one plane frame. The balls are
placed touching (ball 1 at the origin, ball 2 at ``2R n``; a cushion line or jaw circle at the
nose height, the ball at ``R`` from it horizontally) and the model's ``solve`` is called
directly (no re-positioning). Result: ``{"results": [{"v1", "w1", "v2", "w2"} | {"v", "w"} |
{"error"}], "version"}`` with velocities as (2,) and spins (3,).

The models are pooltool's defaults (``default_resolver``): ``FrictionalInelastic`` with
``AlciatoreBallBallFriction(a, b, c)`` and ``StrongeCompliantLinear`` / ``...Circular`` with
``omega_ratio``.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def main() -> None:
    import pooltool as pt
    from pooltool.objects.table.components import CircularCushionSegment, LinearCushionSegment
    from pooltool.physics.resolve.ball_ball.friction import AlciatoreBallBallFriction
    from pooltool.physics.resolve.ball_ball.frictional_inelastic import FrictionalInelastic
    from pooltool.physics.resolve.ball_cushion.stronge_compliant.model import (
        StrongeCompliantCircular,
        StrongeCompliantLinear,
    )

    req = json.load(sys.stdin)
    b, fr = req["ball"], req["friction"]
    h, ratio = float(req["nose_height"]), float(req["omega_ratio"])
    R = float(b["R"])
    params = {key: float(b[key]) for key in ("R", "m", "e_b", "e_c", "f_c")}
    bb = FrictionalInelastic(friction=AlciatoreBallBallFriction(
        a=float(fr["a"]), b=float(fr["b"]), c=float(fr["c"])))  # fmt: skip
    lin = StrongeCompliantLinear(omega_ratio=ratio)
    circ = StrongeCompliantCircular(omega_ratio=ratio)

    def ball(name, xy, v, w):
        out = pt.Ball.create(name, xy=(float(xy[0]), float(xy[1])), **params)
        out.state.rvw[1] = [float(v[0]), float(v[1]), 0.0]
        out.state.rvw[2] = [float(x) for x in w]
        out.state.s = 2  # pooltool.constants.sliding
        return out

    results = []
    for case in req["cases"]:
        n = np.asarray(case["n"], float)
        try:
            if case["kind"] == "ball_ball":
                b1 = ball("1", (0.0, 0.0), case["v1"], case["w1"])
                b2 = ball("2", 2 * R * n, case["v2"], case["w2"])
                b1, b2 = bb.solve(b1, b2)
                results.append({"v1": b1.state.rvw[1][:2].tolist(), "w1": b1.state.rvw[2].tolist(),
                                "v2": b2.state.rvw[1][:2].tolist(),
                                "w2": b2.state.rvw[2].tolist()})  # fmt: skip
            elif case["kind"] == "cushion":
                along = np.array([-n[1], n[0]])
                seg = LinearCushionSegment(
                    "c", p1=np.array([*(-along), h]), p2=np.array([*along, h])
                )
                b1 = ball("1", R * n, case["v"], case["w"])
                b1, _ = lin.solve(b1, seg)
                results.append({"v": b1.state.rvw[1][:2].tolist(), "w": b1.state.rvw[2].tolist()})
            elif case["kind"] == "jaw":
                rj = float(case["jaw_radius"])
                seg = CircularCushionSegment("j", center=np.array([0.0, 0.0, h]), radius=rj)
                b1 = ball("1", (R + rj) * n, case["v"], case["w"])
                b1, _ = circ.solve(b1, seg)
                results.append({"v": b1.state.rvw[1][:2].tolist(), "w": b1.state.rvw[2].tolist()})
            else:
                results.append({"error": f"unknown kind {case['kind']!r}"})
        except Exception as exc:  # noqa: BLE001 - a case pooltool fails on is reported
            results.append({"error": repr(exc)[:300]})
    json.dump({"results": results, "version": pt.__version__}, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
