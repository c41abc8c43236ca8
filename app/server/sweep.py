"""The dashboard's "score over angle for each power" chart data.

The planner's plan object carries no per-angle scores, so the server computes a chart sweep of
its own after the shot has gone to the µC (off the button-to-shot path): ``CHART_ANGLES``
directions per power, each simulated and judged by the game's rules exactly as the planner's
sweep is (``physics.rules``: the score without position play), shots the robot cannot take
left out (``null``). If a plan does carry ``sweep`` data, the dashboard uses that instead.

``CHART_ANGLES`` is 64 so that each power is one batch of the simulator's 64-shot compiled size.
"""

from __future__ import annotations

import math

import numpy as np

from physics.params import Params

CHART_ANGLES = 64  # directions per power on the chart (5.6° apart)


def chart_sweep(balls: np.ndarray, group: str, params: Params) -> dict:
    """``{"angles": [deg × CHART_ANGLES], "scores": [[score or None × CHART_ANGLES] × 3]}``."""
    import physics
    from physics import robot, rules

    game_rules = rules.get("eight_ball")
    balls = np.asarray(balls, float)
    present = ~np.isnan(balls[:, 0])
    angles = np.arange(CHART_ANGLES) * (2 * math.pi / CHART_ANGLES)
    feasible = robot.feasible(balls, angles, params)
    scores = []
    for speed in params.powers.speeds:
        out = physics.simulate(balls, angles, np.full(CHART_ANGLES, speed), params)
        verdict = game_rules.judge(out, present, group, params)
        scores.append([float(s) if ok else None
                       for s, ok in zip(verdict.score, feasible, strict=True)])
    return {"angles": [math.degrees(a) for a in angles], "scores": scores}
