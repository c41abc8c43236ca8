"""``poolbot plan IMAGE_OR_STATE``: one shot plan from a saved photo or a table-state file.

The input is read by :func:`app.table_input.read_file`: a photo (an image suffix, or bytes that
start like a JPEG or PNG) goes through ``vision.detect``; a ``.json`` file holds
``[[x, y] or null × 16]`` or ``{"balls": [...], "group": ...}`` (its ``group`` is the robot's
group unless ``--group`` is given); anything else is the 16-line table-state file. A cold first
run says on stderr that it compiles the simulator; the compiled programs are kept on disk
(``physics.compiled``, shared with ``poolbot serve``), so a later run loads them, starting as
soon as the input is read.
Exit status: 0 with a shot, 1 when no shot was found (the message and a hint on stderr;
``--json`` still prints the plan), 2 on bad input.
"""

from __future__ import annotations

import json
import math
import sys

from app.cli import add_common, load_params
from physics.errors import BadInput

GROUPS = ("open", "solids", "stripes")


def register(sub) -> None:
    p = sub.add_parser("plan", help="plan one shot from a photo or a table-state file")
    p.add_argument("source", metavar="IMAGE_OR_STATE", help="photo, table-state file or .json")
    p.add_argument(
        "--group", choices=GROUPS,
        help="the robot's ball group (default: the .json file's \"group\", else open table)",
    )  # fmt: skip
    p.add_argument("--no-paths", action="store_true",
                   help="skip the predicted ball paths of --json (the text output has none, "
                        "so it never simulates them)")
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from app.cli.progress import announce_compiles
    from app.table_input import read_file
    from physics import compiled

    params = load_params(args)
    balls, warnings = read_file(args.source, params)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    group = args.group or file_group(args.source) or "open"
    paths = args.json and not args.no_paths
    # the input is good: load the simulator while the planner is imported (a run with paths
    # uses one program more, so it keeps its own list)
    compiled.prefetch("plan-paths" if paths else "plan")
    announce_compiles()
    from physics.planner import plan

    result = plan(balls, group, params, paths=paths)
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        _print(result, params)
    if result.shot is None:
        print(f"poolbot plan: no shot: {result.message}", file=sys.stderr)
        print(f"hint: {result.hint}", file=sys.stderr)
        return 1
    return 0


def file_group(source: str) -> str | None:
    """The ``group`` of a ``.json`` state object, None when it has none; checked."""
    from app.table_input import parse_json, read_bytes

    if not source.lower().endswith(".json"):
        return None
    obj = parse_json(read_bytes(source), source)
    group = obj.get("group") if isinstance(obj, dict) else None
    if group is not None and group not in GROUPS:
        raise BadInput(f"{source}: unknown group {group!r}",
                       hint='"group" is "open", "solids" or "stripes"', code="invalid_table_state")
    return group


def score_scale(params) -> str:
    """What a score means, from the planner's weights."""
    w = params.planner
    return (f"{w.weight_pot:+g} a ball potted, {w.weight_foul:+g} a foul, "
            f"{w.weight_scratch:+g} a scratch, {w.weight_position:+g} × next-pot chance")


def what_it_is(intent: str, success: float, position: float, handed: float,
               practice: bool) -> str:
    """A shot's kind in words: a pot attempt's chance, or what a non-pot plays for."""
    if intent == "pot":
        return f"pot attempt, succeeds {success:.0%} of the time"
    if practice:
        return f"position shot (pots nothing as aimed), next pot {position:.0%}"
    return f"safety (pots nothing as aimed), leaves the opponent {handed:.0%}"


def _print(result, params) -> None:
    if result.shot is None:
        return
    s = result.shot
    print(
        f"shot: x {s.x:.4f} m, y {s.y:.4f} m, angle {math.degrees(s.angle):.2f}° "
        f"({s.angle:.4f} rad), power {s.power}"
    )
    print(f"why: {result.message}")
    practice = "practice" in (result.message or "")
    kind = what_it_is(result.intent, result.success_probability, result.position_value,
                      result.opponent_value, practice)
    print(
        f"group {result.group}{' (on the eight)' if result.on_eight else ''}: {kind}; "
        f"expected score {result.score:.3f} ({score_scale(params)})"
    )
    for k, alt in enumerate(sorted(result.alternatives, key=lambda a: -a["score"]), 1):
        a = alt["shot"]
        pots = ", ".join(f"{b} in pocket {p}" for b, p in alt["predicted"]["pocketed"]) or "none"
        kind = what_it_is(alt.get("intent", "pot"), alt["success_probability"],
                          alt.get("position_value", 0.0), alt.get("opponent_value", 0.0),
                          practice)
        print(
            f"  runner-up {k}: angle {math.degrees(a['angle']):.2f}°, power {a['power']}, "
            f"score {alt['score']:.3f}, pots {pots}; {kind}"
        )
    c = result.counts
    t = result.timings
    print(
        f"simulated {c.get('candidates', 0)} candidates + {c.get('samples', 0)} noise samples "
        f"+ {c.get('confirm_samples', 0)} confirming {c.get('confirmed', 0)} finalists; "
        + ", ".join(f"{k} {v:.3f} s" for k, v in t.items())
    )
