"""``poolbot calibrate RECORDS.jsonl … -o fitted.toml``: read and screen the records, fit,
print the report (or ``--json``) and write a parameters file ``physics.Params.load`` reads."""

from __future__ import annotations

import json
import sys

from physics.calibrate.report import report
from physics.calibrate.solve import fit
from physics.jsonable import plain
from physics.params import Params
from physics.records import ShotRecord, outcome_problem, read_records


def register(p) -> None:
    """Options of ``poolbot calibrate`` (``p``: its argparse parser)."""
    from app.cli import add_common

    p.add_argument("records", nargs="+", metavar="RECORDS.jsonl", help="shot record files")
    p.add_argument("-o", "--output", metavar="FILE", help="write the fitted parameters file")
    p.add_argument("--no-screen", action="store_true",
                   help="keep records whose after state cannot be the shot's outcome")
    p.add_argument("--search", action="store_true",
                   help="start with a global search of the constants (for a table far from the "
                   "starting values; many times slower)")  # fmt: skip
    add_common(p)
    p.set_defaults(func=main)


def screen(records: list[ShotRecord], params: Params) -> tuple[list[ShotRecord], list[str]]:
    """Records whose after state can be their shot's outcome, and why the others were left out."""
    kept, left = [], []
    for r in records:
        why = outcome_problem(r, params)
        if why is None:
            kept.append(r)
        else:
            left.append(f"{r.source}: left out: {why}")
    return kept, left


def main(args) -> int:
    from app.cli import load_params

    params = load_params(args)
    say = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
    records, problems = read_records(args.records, params)
    for line in problems:
        print(line, file=sys.stderr)
    left: list[str] = []
    if not args.no_screen:
        records, left = screen(records, params)
        for line in left:
            print(line, file=sys.stderr)
    say(f"poolbot calibrate: {len(records)} usable records ({len(problems)} bad lines, "
        f"{len(left)} left out) from {len(args.records)} file(s)")  # fmt: skip
    result = fit(records, params, say=say, search=args.search)
    if args.json:
        out = result.to_json()
        out.update({"bad_lines": problems, "left_out": left})
        json.dump(plain(out), sys.stdout, allow_nan=False)
        print()
    else:
        print(report(result))
    if args.output:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(result.to_toml())
        Params.load(args.output)  # what we wrote must load
        say(f"wrote {args.output}")
    return 0
