"""``poolbot detect IMAGE -o state.txt [--draw out.png] [--json]``: the vision stage alone.

``poolbot detect IMAGE --known STATE --save-archetypes colours.json`` instead measures the ball
colours from a photo of a known layout (e.g. a rack placed by hand) and saves them; later runs
use them with ``--archetypes colours.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

from app.cli import add_common, load_params


def register(sub) -> None:
    p = sub.add_parser("detect", help="photo → table-state file (the vision stage)")
    p.add_argument("image", help="photo of the table (JPEG or PNG)")
    p.add_argument("-o", "--output", metavar="STATE", help="write the 16-line table-state file")
    p.add_argument("--draw", metavar="PNG", help="write the photo annotated with what was found")
    p.add_argument("--calibration", metavar="JSON",
                   help='saved corners {"corners": [[u, v] × 4]} in table order')
    p.add_argument("--archetypes", metavar="JSON", help="ball colours from a calibration")
    p.add_argument("--known", metavar="STATE",
                   help="the table state in the photo: measure the ball colours from it")
    p.add_argument("--save-archetypes", metavar="JSON",
                   help="with --known: where to save the measured ball colours")
    add_common(p)
    p.set_defaults(func=main)


def main(args) -> int:
    import cv2

    from app.table_input import detect, read_photo
    from physics import table_state
    from physics.errors import BadInput
    from vision import archetypes as arch
    from vision.pipeline import draw

    params = load_params(args)
    image = read_photo(args.image, params)
    calibration = None
    if args.calibration:
        try:
            calibration = json.loads(Path(args.calibration).read_text())
        except (OSError, ValueError) as exc:
            raise BadInput(f"calibration file unreadable: {exc}",
                           hint='write {"corners": [[u, v], …]}') from None
    if args.known or args.save_archetypes:
        return _calibrate(args, params, image, calibration)
    table = arch.load(args.archetypes) if args.archetypes else None
    found = detect(image, params, calibration, table)
    if args.output:
        table_state.write(args.output, found.balls)
    if args.draw:
        cv2.imwrite(args.draw, draw(image, found))
    if args.json:
        print(json.dumps(found.to_json()))
    else:
        n = int((found.confidence > 0).sum())
        print(f"{n} balls found" + (f", state written to {args.output}" if args.output else ""))
        if not args.output:
            print(table_state.format_state(found.balls), end="")
        for w in found.warnings:
            print(f"warning: {w}")
    return 0


def _calibrate(args, params, image, calibration) -> int:
    from physics import table_state
    from physics.errors import BadInput
    from vision import archetypes as arch
    from vision.identify import calibrate_archetypes

    if not (args.known and args.save_archetypes):
        raise BadInput("--known and --save-archetypes go together",
                       hint="poolbot detect PHOTO --known STATE --save-archetypes colours.json")
    known = table_state.read(args.known, params)
    table = calibrate_archetypes(image, known, params, calibration)
    try:
        arch.save(table, args.save_archetypes)
    except OSError as exc:
        raise BadInput(f"cannot write {args.save_archetypes}: {exc.strerror}",
                       hint="give a path in a writable folder") from None
    if args.json:
        print(json.dumps({"archetypes": {str(k): v for k, v in table.items()}}))
    else:
        print(f"ball colours measured from {args.image}, saved to {args.save_archetypes}")
    return 0
