"""The ``poolbot`` command line: one subcommand per module, dispatched lazily.

Each subcommand lives in its own module (``app/cli_<name>.py``) exposing
``register(subparsers)``, which adds its parser and sets ``func(args) -> int``. Modules import
their heavy dependencies (JAX, OpenCV) inside ``func`` so that ``poolbot firmware`` starts fast.

Exit status: 0 success, 2 bad input (one line reason + hint on stderr), 1 other failure.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from physics.errors import BadInput

COMMANDS = ["serve", "plan", "detect", "render", "simulate", "firmware", "bench", "selfplay"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="poolbot", description="Control software of an autonomous 8-ball pool robot."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"app.cli_{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"app.cli_{name}":
                raise
            continue
        module.register(sub)
    return parser


def add_common(p: argparse.ArgumentParser) -> None:
    """The options every computing command takes."""
    p.add_argument("--params", metavar="FILE", help="parameters file (poolbot.toml)")
    p.add_argument("--json", action="store_true", help="print one JSON object, nothing else")


def load_params(args):
    from physics.params import Params

    return Params.from_args(args)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except BadInput as exc:
        print(f"poolbot {args.command}: {exc.detail}", file=sys.stderr)
        if exc.hint:
            print(f"hint: {exc.hint}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
