"""``poolbot bench NAME``: the benchmarks, each printing its figures (``--json``: one object).

Each benchmark module exposes ``register(parser)`` (its own options) and ``main(args) -> int``.
"""

from __future__ import annotations

import importlib

from app.cli import add_common

BENCHES = {
    "physics": ("physics.bench", "simulator speed (shots/s), compile time, pooltool comparison"),
    "plan": ("physics.bench_plan", "full plan time per stage on mid-game layouts"),
    "vision": ("vision.bench", "detection accuracy and speed on rendered and real photos"),
    "firmware": ("firmware.bench", "worst-case motion time and step rate"),
    "pipeline": ("app.server.bench_pipeline", "button to shot frame on the virtual robot"),
    "load": ("app.server.bench_load", "cancel latency under queued plans, memory, disk recovery"),
    "calibrate": ("physics.bench_calibrate", "constants recovered from simulated shot records"),
    "ball-in-hand": ("physics.bench_ball_in_hand",
                     "next ball potted from the planner's placement vs where the cue ball lies"),
}


def register(sub) -> None:
    p = sub.add_parser("bench", help="run a benchmark and print its figures")
    names = p.add_subparsers(dest="bench", metavar="NAME")
    for name, (module_name, help_text) in BENCHES.items():
        q = names.add_parser(name, help=help_text)
        add_common(q)
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            q.set_defaults(func=_missing(name))
            continue
        module.register(q)
        q.set_defaults(func=module.main)


def _missing(name):
    def run(args) -> int:
        print(f"poolbot bench {name}: this benchmark is not built yet")
        return 1

    return run
