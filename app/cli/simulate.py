"""``poolbot simulate STATE --angle A --power P``: one shot through the physics, its outcome.

``--angle`` is in radians unless ``--degrees``; an angle beyond a full turn (> 2π) without
``--degrees`` is refused with the suggestion, as it is almost surely meant in degrees. A shot
that touches no ball is called a foul ("foul: nothing hit"), as is a scratch.
"""

from __future__ import annotations

import json
import math

from app.cli import add_common, load_params


def register(sub) -> None:
    p = sub.add_parser("simulate", help="one shot through the physics; outcome")
    p.add_argument("state", metavar="STATE",
                   help="table-state file (16 lines 'x, y') or .json; not a photo")
    p.add_argument("--angle", type=float, required=True,
                   help="launch direction, rad in [0, 2π) CCW from +x (degrees with --degrees)")
    p.add_argument("--degrees", action="store_true", help="--angle is in degrees")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--power", type=int, choices=(1, 2, 3), default=2, help="1 soft, 2, 3 hard")
    group.add_argument("--speed", type=float, help="cue-ball launch speed, m/s (instead of power)")
    p.add_argument("--paths", action="store_true", help="with --json: the sampled paths")
    add_common(p)
    p.set_defaults(func=run)


def outcome_json(out, i: int = 0, paths: bool = False) -> dict:
    """The ``simulate --json`` object of shot ``i`` of a :class:`physics.simulator.SimResult`."""
    pocket = out.pocket[i]
    final = out.final[i]
    data = {
        "first_contact": int(out.first_contact[i]) if out.first_contact[i] >= 0 else None,
        "pocketed": [[int(b), int(pocket[b])] for b in range(16) if pocket[b] >= 0],
        "final": [None if math.isnan(x) else [float(x), float(y)] for x, y in final],
        "cushion_after_contact": bool(out.cushion_after_contact[i]),
        "scratch": bool(pocket[0] >= 0),
        "rest_time": float(out.rest_time[i]),
    }
    if paths and out.paths is not None:
        path = out.paths[i]
        moved = [
            b for b in range(16)
            if not math.isnan(path[0, b, 0]) and (
                math.isnan(final[b, 0]) or abs(path[0, b] - final[b]).max() > 1e-9
            )
        ]  # fmt: skip
        n = min(len(path), int(math.ceil(out.rest_time[i] / out.dt)) + 1)
        data["paths"] = {
            "dt": out.dt,
            "balls": {
                str(b): [
                    [round(float(x), 5), round(float(y), 5)]
                    for x, y in path[:n, b]
                    if not math.isnan(x)
                ]
                for b in moved
            },
        }
    return data


def run(args) -> int:
    import physics
    from app.cli.progress import announce_compiles
    from app.cli.state_file import read_state
    from physics.errors import BadInput

    params = load_params(args)
    if not math.isfinite(args.angle):
        raise BadInput(f"angle {args.angle} is not a number", hint="give --angle in radians")
    if not args.degrees and abs(args.angle) > 2 * math.pi:
        raise BadInput(
            f"angle {args.angle:g} rad is more than a full turn (2π ≈ 6.283 rad)",
            hint=f"if you mean {args.angle:g}°, add --degrees", code="bad_angle",
        )
    balls = read_state(args.state, params, "simulate")
    angle = math.radians(args.angle) if args.degrees else args.angle
    angle %= 2 * math.pi
    speed = args.speed if args.speed is not None else params.power_speed(args.power)
    if not (math.isfinite(speed) and 0 < speed <= 12.0):
        raise BadInput(f"speed {speed} m/s is out of range", hint="give 0 < --speed <= 12")
    from physics import compiled

    compiled.prefetch("simulate")
    announce_compiles()
    out = physics.simulate(balls, [angle], [speed], params, paths=args.paths)
    data = outcome_json(out, 0, paths=args.paths)
    if args.json:
        print(json.dumps(data))
        return 0
    fc = data["first_contact"]
    print(f"shot: angle {math.degrees(angle):.2f}°, speed {speed:.2f} m/s")
    print(f"first contact: {'none' if fc is None else f'ball {fc}'}")
    if fc is None:
        print("foul: nothing hit")
    elif data["scratch"]:
        print("foul: scratch (the cue ball was pocketed)")
    pots = ", ".join(f"ball {b} in pocket {k}" for b, k in data["pocketed"]) or "none"
    print(f"pocketed: {pots}{'  (scratch)' if data['scratch'] else ''}")
    print(f"cushion after contact: {'yes' if data['cushion_after_contact'] else 'no'}")
    print(f"at rest after {data['rest_time']:.2f} s")
    return 0
