"""``poolbot render STATE -o photo.png``: the synthetic camera's photo of a table state."""

from __future__ import annotations

import json

from app.cli import add_common, load_params


def register(sub) -> None:
    p = sub.add_parser("render", help="table-state file → synthetic photo")
    p.add_argument("state", help="table-state file (16 lines x, y)")
    p.add_argument("-o", "--output", required=True, metavar="IMAGE",
                   help="photo to write (.png/.jpg)")
    p.add_argument("--elevation", type=float, help="camera elevation, degrees (35-90)")
    p.add_argument("--azimuth", type=float, help="camera direction from the table centre, degrees")
    p.add_argument("--cloth", help="cloth colour: green, blue, teal, red or r,g,b")
    p.add_argument("--seed", type=int, default=0, help="seed of the light, noise and ball spins")
    p.add_argument("--width", type=int, help="image width, px")
    p.add_argument("--height", type=int, help="image height, px")
    p.add_argument("--light", type=float, default=1.0, help="brightness factor")
    p.add_argument("--cue-stick", action="store_true", help="lay a cue across the table")
    add_common(p)
    p.set_defaults(func=main)


def main(args) -> int:
    import cv2

    from physics import table_state
    from physics.errors import BadInput
    from vision.synthetic import render

    params = load_params(args)
    balls = table_state.read(args.state, params)
    if args.elevation is not None and not 10 <= args.elevation <= 90:
        raise BadInput("elevation must be between 10 and 90 degrees", hint="use --elevation 60")
    for name in ("width", "height"):
        v = getattr(args, name)
        if v is not None and not 160 <= v <= 12000:
            raise BadInput(f"--{name} must be 160-12000 px", hint="use e.g. --width 4032")
    image = render(balls, params, args.elevation, args.azimuth, args.cloth, args.seed,
                   args.width, args.height, light=args.light, cue_stick=args.cue_stick)
    if not cv2.imwrite(args.output, image):
        raise BadInput(f"cannot write {args.output}",
                       hint="use a .png or .jpg name in a writable folder")
    if args.json:
        print(json.dumps({"image": args.output, "width": image.shape[1], "height": image.shape[0]}))
    else:
        print(f"wrote {args.output} ({image.shape[1]}×{image.shape[0]})")
    return 0
