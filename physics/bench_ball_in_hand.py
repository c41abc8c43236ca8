"""``poolbot bench ball-in-hand``: what the planner's placement of the cue ball is worth.

On seeded mid-game layouts (the robot on solids, 1 to 6 balls of each group and the eight), the
robot has ball in hand. Two plans are made of each table as the robot sees it (each ball off by
the position noise), both in game mode:

- *placed*: :func:`physics.planner.plan` with ``ball_in_hand`` (the placement search of
  ``planner.ball_in_hand_stage``, behind the head string with ``--kitchen``), played from the
  chosen spot;
- *where it lies*: the plan from where the layout left the cue ball (what ball in hand is worth
  without the search).

Each planned shot is played ``--draws`` times with the execution noise (aim, speed) on the true
table, in the world of ``--world`` (poolbot's physics, or pooltool's default models), and judged
by the rules: the share that pot an own ball legally (the next ball potted) is printed for both,
beside the planner's prediction, with the target (placed ≥ 90 %).
"""

from __future__ import annotations

import json
import time

import numpy as np

TARGET_POTTED = 0.9  # issue 14: ball-in-hand placement pots the next ball this often, at least
GROUP = "solids"


def register(parser) -> None:
    parser.add_argument("--layouts", type=int, default=24, help="mid-game layouts (default 24)")
    parser.add_argument("--seed", type=int, default=0, help="seed of layouts, views and noise")
    parser.add_argument("--draws", type=int, default=8,
                        help="noisy executions of each planned shot (default 8)")  # fmt: skip
    parser.add_argument("--kitchen", action="store_true",
                        help="ball in hand behind the head string (after a break scratch)")
    parser.add_argument("--world", choices=("poolbot", "pooltool"), default="poolbot",
                        help="the physics the shots are really played in")  # fmt: skip
    parser.add_argument("--pooltool", metavar="PYTHON", help="pooltool's interpreter (--world "
                        "pooltool)")  # fmt: skip


def layouts(n: int, seed: int, params) -> list[np.ndarray]:
    from physics.layouts import mid_game_layout

    rng = np.random.default_rng([seed, 14])
    return [mid_game_layout(params, rng, int(rng.integers(1, 7)), int(rng.integers(1, 7)))
            for _ in range(n)]  # fmt: skip


def played(balls: np.ndarray, shot, params, draws: int, rng: np.random.Generator) -> float:
    """The share of ``draws`` noisy executions of ``shot`` (a ``robot.Shot``) from ``balls`` that
    pot an own ball legally (or win), in the current world (:mod:`physics.worlds`)."""
    from physics import noise, rules, worlds

    aims, speeds = noise.executed(np.full(draws, shot.angle),
                                  np.full(draws, params.power_speed(shot.power)), params.noise,
                                  rng)  # fmt: skip
    out = worlds.play(balls, aims, speeds, params)
    verdict = rules.get(params.planner.game).judge(out, ~np.isnan(balls[:, 0]), GROUP, params)
    return float(np.mean(verdict.success))


def run(n: int, seed: int, params, draws: int = 8, kitchen: bool = False) -> dict:
    """Both plans of every layout, each shot played ``draws`` times; the figures."""
    from physics.layouts import cue_free_spot, head_spot
    from physics.planner import plan
    from physics.selfplay import observe

    game = params.with_values({"planner": {"practice": False}})
    rows = {"placed": [], "lies": []}
    predicted = {"placed": [], "lies": []}
    seconds = {"placed": [], "lies": []}
    no_shot = {"placed": 0, "lies": 0}
    for k, balls in enumerate(layouts(n, seed, params)):
        rng = np.random.default_rng([seed, k])
        seen = observe(balls, params, rng)
        lies = balls.copy()
        if kitchen and lies[0, 0] > params.table.length / 4:  # beyond the head string: the
            lies[0] = cue_free_spot(lies, head_spot(params), params)  # head spot's nearest
            seen = seen.copy()
            seen[0] = lies[0]
        for name in ("placed", "lies"):
            t0 = time.perf_counter()
            p = plan(seen, GROUP, game, paths=False, ball_in_hand=name == "placed",
                     kitchen=kitchen and name == "placed")  # fmt: skip
            seconds[name].append(time.perf_counter() - t0)
            if p.shot is None:
                no_shot[name] += 1
                rows[name].append(0.0)
                continue
            table = balls.copy()
            if p.place is not None:
                table[0] = p.place
            rows[name].append(played(table, p.shot, params, draws, rng))
            predicted[name].append(p.success_probability)

    def side(name):
        return {"potted": float(np.mean(rows[name])) if rows[name] else 0.0,
                "predicted": float(np.mean(predicted[name])) if predicted[name] else None,
                "no_shot": no_shot[name],
                "median_plan_seconds": float(np.median(seconds[name])) if seconds[name]
                else None}  # fmt: skip

    placed, lies = side("placed"), side("lies")
    return {"layouts": n, "seed": seed, "draws": draws, "kitchen": kitchen,
            "placed": placed, "where_it_lies": lies,
            "target_met": placed["potted"] >= TARGET_POTTED}  # fmt: skip


def main(args) -> int:
    from app.cli import load_params
    from physics import worlds
    from physics.errors import BadInput

    if args.layouts < 1 or args.draws < 1:
        raise BadInput("--layouts and --draws must be at least 1",
                       hint="e.g. --layouts 24 --draws 8")  # fmt: skip
    params = load_params(args)
    with worlds.playing(worlds.make(args.world, params, args.pooltool)):
        figures = run(args.layouts, args.seed, params, args.draws, args.kitchen)
    figures["world"] = args.world
    if args.json:
        print(json.dumps(figures))
        return 0
    p, q = figures["placed"], figures["where_it_lies"]
    where = "behind the head string" if args.kitchen else "anywhere"
    print(f"bench ball-in-hand: {args.layouts} mid-game layouts (robot on solids), seed "
          f"{args.seed}, ball in hand {where}; each planned shot played {args.draws} times with "
          f"the execution noise in {args.world}; planner in game mode")
    for label, s in (("placed by the planner", p), ("left where it lies", q)):
        pred = "-" if s["predicted"] is None else f"{s['predicted']:.1%}"
        print(f"  {label:24} next ball potted {s['potted']:.1%} (predicted {pred}), "
              f"no shot {s['no_shot']}, median plan {s['median_plan_seconds']:.2f} s")
    print(f"target placement pots the next ball >= {TARGET_POTTED:.0%}: {p['potted']:.1%} "
          f"{'met' if figures['target_met'] else 'NOT met'} (where it lies: {q['potted']:.1%})")
    return 0
