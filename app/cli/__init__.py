"""The ``poolbot`` command line: one subcommand per module, dispatched lazily.

Each subcommand lives in its own module of this package (``app/cli/<name>.py``) exposing
``register(subparsers)``, which adds its parser and sets ``func(args) -> int``. Modules import
their heavy dependencies (JAX, OpenCV) inside ``func`` so that ``poolbot firmware`` starts fast.

Exit status: 0 success, 2 bad input (one line reason + hint on stderr), 1 other failure. With
``--json`` anywhere on the command line every error — a bad option included — is instead one
JSON object ``{"error", "detail", "hint"}`` on standard output, still with exit status 2.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import json
import sys

from app.version import version
from physics.errors import BadInput

# Commands that finish in seconds: they run without Python's cyclic garbage collector. JAX's and
# the planner's imports make millions of objects, and the collector's passes over them were
# 0.3-0.45 s of a warm `poolbot plan` (A/B, 2026-12-15); what such a command leaves in cycles is
# freed when it exits. The server, self-play and the benchmarks keep the collector.
ONE_SHOT = frozenset({"plan", "simulate", "detect", "render"})

COMMANDS = ["serve", "plan", "detect", "render", "simulate", "firmware", "bench", "selfplay"]


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors are :class:`BadInput` (so ``--json`` can print them)."""

    def error(self, message: str):
        raise BadInput(message, hint=f"see '{self.prog} --help'", code="usage")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="poolbot", description="Control software of an autonomous 8-ball pool robot."
    )
    parser.add_argument("--version", action="version", version=f"poolbot {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"app.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"app.cli.{name}":
                raise
            continue
        module.register(sub)
    from physics import calibrate  # fits the table's constants from shot records

    calibrate.register(sub.add_parser("calibrate", help="fit the table's constants from shots"))
    return parser


def add_common(p: argparse.ArgumentParser) -> None:
    """The options every computing command takes."""
    p.add_argument("--params", metavar="FILE", help="parameters file (poolbot.toml)")
    p.add_argument("--json", action="store_true", help="print one JSON object, nothing else")


def load_params(args):
    """The parameters of a command: its ``--params`` file, then the environment."""
    from physics.params import Params

    return Params.from_args(args)


def report(exc: BadInput, command: str | None, as_json: bool) -> int:
    """Tell the user about bad input: one JSON object on stdout, or the reason and hint on
    stderr. Returns the exit status, 2."""
    if as_json:
        print(json.dumps({"error": exc.code, "detail": exc.detail, "hint": exc.hint}))
        return 2
    print(f"poolbot{f' {command}' if command else ''}: {exc.detail}", file=sys.stderr)
    if exc.hint:
        print(f"hint: {exc.hint}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv == ["--version"]:  # without loading every subcommand
        print(f"poolbot {version()}")
        return 0
    as_json = "--json" in argv
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except BadInput as exc:
        return report(exc, next((a for a in argv if a in COMMANDS), None), as_json)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    collecting = gc.isenabled()
    if args.command in ONE_SHOT:
        gc.disable()
    try:
        return int(args.func(args) or 0)
    except BadInput as exc:
        return report(exc, args.command, as_json or getattr(args, "json", False))
    except KeyboardInterrupt:
        return 130
    finally:
        if collecting:  # called in-process (tests, a script): the caller's collector back on
            gc.enable()
