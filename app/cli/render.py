"""``poolbot render STATE -o photo.png``: the synthetic camera's photo of a table state.

Every option is checked against the range its help gives before anything is drawn."""

from __future__ import annotations

import json

from app.cli import add_common, load_params

ELEVATION = (35.0, 90.0)  # degrees: the camera heights the synthetic photos (and vision) cover
LIGHT = (0.1, 4.0)  # brightness factor: dim room to glare; 0 or less is a black image
SIZE = (160, 12000)  # px


def register(sub) -> None:
    p = sub.add_parser("render", help="table-state file → synthetic photo")
    p.add_argument("state", help="table-state file (16 lines x, y) or .json; not a photo")
    p.add_argument("-o", "--output", required=True, metavar="IMAGE",
                   help="photo to write (.png/.jpg)")
    p.add_argument("--elevation", type=float,
                   help=f"camera elevation, degrees ({ELEVATION[0]:g}-{ELEVATION[1]:g})")
    p.add_argument("--azimuth", type=float, help="camera direction from the table centre, degrees")
    p.add_argument("--cloth", help="cloth colour: green, blue, teal, red or r,g,b")
    p.add_argument("--seed", type=int, default=0, help="seed of the light, noise and ball spins")
    p.add_argument("--width", type=int, help=f"image width, px ({SIZE[0]}-{SIZE[1]})")
    p.add_argument("--height", type=int, help=f"image height, px ({SIZE[0]}-{SIZE[1]})")
    p.add_argument("--light", type=float, default=1.0,
                   help=f"brightness factor ({LIGHT[0]:g}-{LIGHT[1]:g}, default 1)")
    p.add_argument("--cue-stick", action="store_true", help="lay a cue across the table")
    add_common(p)
    p.set_defaults(func=main)


def main(args) -> int:
    from physics.errors import BadInput

    check(args)  # before the slow imports
    import cv2

    from app.cli.state_file import read_state
    from vision.synthetic import render

    params = load_params(args)
    balls = read_state(args.state, params, "render")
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


def check(args) -> None:
    """:class:`BadInput` for an option outside the range its help gives."""
    import math

    from physics.errors import BadInput

    lo, hi = ELEVATION
    if args.elevation is not None and not lo <= args.elevation <= hi:
        raise BadInput(f"--elevation {args.elevation:g} is outside {lo:g}-{hi:g} degrees",
                       hint="90 looks straight down; use e.g. --elevation 60")
    lo, hi = LIGHT
    if not (math.isfinite(args.light) and lo <= args.light <= hi):
        raise BadInput(f"--light {args.light:g} is outside {lo:g}-{hi:g}",
                       hint="1 is normal light, 0.5 dim, 2 bright")
    if args.azimuth is not None and not math.isfinite(args.azimuth):
        raise BadInput("--azimuth is not a number", hint="give degrees, e.g. --azimuth 30")
    for name in ("width", "height"):
        v = getattr(args, name)
        if v is not None and not SIZE[0] <= v <= SIZE[1]:
            raise BadInput(f"--{name} {v} is outside {SIZE[0]}-{SIZE[1]} px",
                           hint="use e.g. --width 4032 --height 3024")
