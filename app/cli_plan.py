"""``poolbot plan IMAGE_OR_STATE``: one shot plan from a saved photo or a table-state file.

The input is a photo when its name ends in an image suffix or its bytes start like a JPEG or
PNG (it goes through ``vision.detect``); a ``.json`` file holds ``[[x, y] or null × 16]`` or
``{"balls": [...]}``; anything else is the 16-line table-state file. Exit status: 0 with a shot,
1 when no shot was found (the message and a hint on stderr; ``--json`` still prints the plan),
2 on bad input.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from app.cli import add_common, load_params
from physics.errors import BadInput

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"}
IMAGE_MAGIC = (b"\xff\xd8\xff", b"\x89PNG", b"BM", b"RIFF")


def register(sub) -> None:
    p = sub.add_parser("plan", help="plan one shot from a photo or a table-state file")
    p.add_argument("source", metavar="IMAGE_OR_STATE", help="photo, table-state file or .json")
    p.add_argument(
        "--group", default="open", choices=["open", "solids", "stripes"],
        help="the robot's ball group (default: open table)",
    )  # fmt: skip
    p.add_argument("--no-paths", action="store_true", help="skip the predicted ball paths")
    add_common(p)
    p.set_defaults(func=run)


def load_balls(source: str, params):
    """The table state in ``source`` (photo, JSON or table-state file) → ``((16, 2), warnings)``."""
    from physics import table_state

    path = Path(source)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise BadInput(f"{path} not found", hint="give a photo or a table-state file") from None
    except OSError as exc:
        raise BadInput(
            f"cannot read {path}: {exc.strerror}", hint="give a photo or a table-state file"
        ) from None
    if path.suffix.lower() in IMAGE_SUFFIXES or data.startswith(IMAGE_MAGIC):
        import vision

        image = vision.decode_image(data, getattr(params.camera, "max_image_pixels", None))
        found = vision.detect(image, params)
        balls, warnings = found.balls, list(found.warnings)
        return table_state.validate(balls, params), warnings
    if path.suffix.lower() == ".json":
        try:
            obj = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BadInput(
                f"{path} is not valid JSON: {exc}",
                hint='give [[x, y] or null × 16] or {"balls": [...]}',
                code="invalid_table_state",
            ) from None
        rows = obj.get("balls") if isinstance(obj, dict) else obj
        return table_state.from_json(rows, params), []
    return table_state.read(path, params), []


def run(args) -> int:
    from physics.planner import plan

    params = load_params(args)
    from physics.jaxconfig import enable_compilation_cache

    enable_compilation_cache()  # shared with ``poolbot serve``: a later run starts warm
    balls, warnings = load_balls(args.source, params)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    result = plan(balls, args.group, params, paths=not args.no_paths)
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        _print(result)
    if result.shot is None:
        print(f"poolbot plan: no shot: {result.message}", file=sys.stderr)
        print(f"hint: {result.hint}", file=sys.stderr)
        return 1
    return 0


def _print(result) -> None:
    if result.shot is None:
        return
    s = result.shot
    print(
        f"shot: x {s.x:.4f} m, y {s.y:.4f} m, angle {math.degrees(s.angle):.2f}° "
        f"({s.angle:.4f} rad), power {s.power}"
    )
    print(f"why: {result.message}")
    print(
        f"group {result.group}{' (on the eight)' if result.on_eight else ''}, "
        f"expected score {result.score:.3f}, success {result.success_probability:.0%}"
    )
    for k, alt in enumerate(result.alternatives, 1):
        a = alt["shot"]
        pots = ", ".join(f"{b}→{p}" for b, p in alt["predicted"]["pocketed"]) or "none"
        print(
            f"  runner-up {k}: angle {math.degrees(a['angle']):.2f}°, power {a['power']}, "
            f"success {alt['success_probability']:.0%}, score {alt['score']:.3f}, pots {pots}"
        )
    c = result.counts
    t = result.timings
    print(
        f"simulated {c.get('candidates', 0)} candidates + {c.get('samples', 0)} noise samples "
        f"+ {c.get('confirm_samples', 0)} confirming {c.get('confirmed', 0)} finalists; "
        + ", ".join(f"{k} {v:.3f} s" for k, v in t.items())
    )
