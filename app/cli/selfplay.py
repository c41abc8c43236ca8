"""``poolbot selfplay --racks N --seed S``: racks played in simulation by the planner and, on
the same breaks, by the straight-in baseline; prints both side by side, and whether the planner
meets its targets: pots most attempts, rarely scratches, and runs twice the baseline's balls per
visit (a planner that does not clearly beat aiming straight at the nearest pocket is not worth
its compute).

``poolbot selfplay --games N --opponent baseline|self``: whole games of 8-ball through
``physics.match`` (breaks alternating, fouls, ball in hand, the eight), the planner in game mode
against the baseline or itself; prints the win rate, balls per visit, fouls, ball in hand and the
breaking side's win rate, and whether the robot wins 90 % against the baseline."""

from __future__ import annotations

import contextlib
import json
import signal
import sys

from app.cli import add_common, load_params
from physics.errors import BadInput

TARGET_POT_SUCCESS = 0.85
TARGET_SCRATCH = 0.02
TARGET_BALLS_RATIO = 2.0
TARGET_PREDICTION_POINTS = 5.0  # the planner's mean predicted success within this of the real


def register(sub) -> None:
    p = sub.add_parser("selfplay", help="play racks in simulation through the planner")
    p.add_argument("--racks", type=int, default=3, help="racks to play (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of racks, breaks and noise")
    p.add_argument("--no-baseline", action="store_true", help="play the planner only")
    p.add_argument("--verbose", action="store_true", help="print every shot on stderr")
    p.add_argument("--games", type=int, default=0, metavar="N",
                   help="play N whole games against --opponent instead of practice racks")
    p.add_argument("--opponent", choices=("baseline", "self"), default="baseline",
                   help="the robot's opponent in --games: the straight-in baseline or itself")
    p.add_argument("--model-error", type=float, default=0.0, metavar="SIGMA",
                   help="play each rack on a table whose frictions and restitutions differ "
                   "from the model by this relative sigma (e.g. 0.1)")
    p.add_argument("--world", choices=("poolbot", "pooltool"), default="poolbot",
                   help="the physics the shots are really played in (the planner always plans "
                   "with poolbot's model); pooltool: its default models")  # fmt: skip
    p.add_argument("--pooltool", metavar="PYTHON", help="pooltool's interpreter (--world pooltool)")
    p.add_argument("--game", action="store_true",
                   help="the planner plans in game mode (safeties allowed)")  # fmt: skip
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from physics import selfplay, worlds

    if args.racks < 1:
        raise BadInput(f"--racks must be at least 1, not {args.racks}", hint="e.g. --racks 4")

    _check_model_error(args)
    params = load_params(args)
    if args.games:
        return _run_games(args, params)
    players = ("planner",) if args.no_baseline else ("planner", "baseline")
    log = _log if args.verbose else None
    with worlds.playing(worlds.make(args.world, params, args.pooltool)) as world, \
            _terminate_as_interrupt():
        stats = selfplay.run(args.racks, args.seed, params, players, log, args.model_error,
                             practice=not args.game)  # fmt: skip
    played = stats[players[0]].racks
    figures = {name: s.to_json() for name, s in stats.items()}
    world_errors = len(getattr(world, "errors", []))
    checks = _targets(figures["planner"], figures.get("baseline"))
    if args.json:
        print(json.dumps({"racks": played, "asked": args.racks, "seed": args.seed,
                          "world": args.world,
                          "game": args.game, "model": params.physics.model,
                          "world_errors": world_errors, "players": figures,
                          "targets": checks}))  # fmt: skip
        return 0
    n = params.noise
    print(
        f"selfplay: {played} racks, seed {args.seed}; noise aim {n.angle_deg}°, "
        f"speed {n.speed_rel:.0%}, position {n.position * 1000:.1f} mm; table's physics off "
        f"the model by σ {args.model_error:.0%}; planner's model noise σ {n.model_rel:.0%}; "
        f"played in {args.world}" + (" (default models)" if args.world == "pooltool" else "")
        + f"; planner in {'game' if args.game else 'practice'} mode; poolbot model "
        + repr(params.physics.model)
        + (f", {world_errors} shots pooltool failed on" if world_errors else "")
        + (f"; interrupted after {played} of {args.racks} racks" if played < args.racks else "")
    )  # fmt: skip
    rows = [
        ("shots", "shots", "{:d}"),
        ("pot attempts", "pot_attempts", "{:d}"),
        ("pot success (of attempts)", "pot_success", "{:.1%}"),
        ("  predicted by the planner", "predicted_pot_success", "{:.1%}"),
        ("position shots/safeties", "safeties_per_shot", "{:.1%}"),
        ("shots that pot (of all)", "success_per_shot", "{:.1%}"),
        ("fouls per shot", "fouls_per_shot", "{:.1%}"),
        ("scratches per shot", "scratches_per_shot", "{:.1%}"),
        ("balls per visit", "balls_per_visit", "{:.2f}"),
        ("racks cleared in one visit", "cleared_in_one_visit", "{:.0%}"),
        ("racks won", "won", "{:d}"),
        ("racks lost", "lost", "{:d}"),
        ("tables with no shot", "no_shot", "{:d}"),
        ("median plan time, s", "median_plan_seconds", "{:.3f}"),
        ("wall time, s", "seconds", "{:.0f}"),
    ]
    print(f"{'':28}" + "".join(f"{p:>12}" for p in figures))
    for label, key, fmt in rows:
        cells = ["-" if f[key] is None else fmt.format(f[key]) for f in figures.values()]
        print(f"{label:28}" + "".join(f"{c:>12}" for c in cells))
    for line in checks.values():
        print(line)
    return 0


def _targets(p: dict, b: dict | None = None) -> dict:
    """The issue's self-play targets on the planner's figures ``p`` (racks or whole games) and,
    with ``b``, the straight-in baseline's on the same racks or games."""
    out = {
        "pot_success": f"target pot success >= {TARGET_POT_SUCCESS:.0%}: "
        f"{p['pot_success']:.1%} {'met' if p['pot_success'] >= TARGET_POT_SUCCESS else 'NOT met'}",
        "scratch": f"target scratches <= {TARGET_SCRATCH:.0%} of shots: "
        f"{p['scratches_per_shot']:.1%} "
        f"{'met' if p['scratches_per_shot'] <= TARGET_SCRATCH else 'NOT met'}",
    }
    if p.get("predicted_pot_success") is not None and p["pot_attempts"]:
        gap = 100 * abs(p["predicted_pot_success"] - p["pot_success"])
        out["prediction"] = (f"target prediction within {TARGET_PREDICTION_POINTS:.0f} points of "
                             f"the pot success: {gap:.1f} points "
                             f"{'met' if gap <= TARGET_PREDICTION_POINTS else 'NOT met'}")
    if b is not None:
        b = b["balls_per_visit"]
        ratio = p["balls_per_visit"] / b if b > 0 else float("inf")
        out["balls_per_visit"] = (
            f"target balls per visit >= {TARGET_BALLS_RATIO:.0f}x baseline: {ratio:.2f}x "
            f"{'met' if ratio >= TARGET_BALLS_RATIO else 'NOT met'}"
        )
    return out


def _log(player, out, verdict, game, intent) -> None:
    from physics import rules

    pots = [int(b) for b in (out.pocket[0] >= 0).nonzero()[0]]
    reason = rules.get(game.rules).REASONS[int(verdict.reason[0])]
    print(
        f"{player} {intent}: first {int(out.first_contact[0])}, pots {pots}, "
        f"{reason}, success {bool(verdict.success[0])}, "
        f"group {game.group}",
        file=sys.stderr,
    )


TARGET_WON_VS_BASELINE = 0.9


def _check_model_error(args) -> None:
    """``--model-error`` in range, and only where poolbot's own physics plays (racks and games)."""
    if not 0 <= args.model_error < 0.5:
        raise BadInput(f"--model-error must be in [0, 0.5), not {args.model_error}",
                       hint="a relative sigma, e.g. 0.1")  # fmt: skip
    if args.world == "pooltool" and args.model_error:
        raise BadInput("--model-error plays on poolbot's physics, not in --world pooltool",
                       hint="leave out --model-error: pooltool is off the model")  # fmt: skip


def _run_games(args, params) -> int:
    """``--games N --opponent baseline|self``: whole games through ``physics.match``."""
    from physics import selfplay, worlds

    if args.games < 1:
        raise BadInput(f"--games must be at least 1, not {args.games}", hint="e.g. --games 10")
    log = _log_game if args.verbose else None
    with worlds.playing(worlds.make(args.world, params, args.pooltool)) as world, \
            _terminate_as_interrupt():
        figures = selfplay.run_games(args.games, args.seed, params, args.opponent, log,
                                     args.model_error)  # fmt: skip
    figures["world"] = args.world
    figures["world_errors"] = len(getattr(world, "errors", []))
    if args.opponent == "baseline":
        met = figures["won"] >= TARGET_WON_VS_BASELINE
        figures["target"] = (f"target won >= {TARGET_WON_VS_BASELINE:.0%} against the baseline: "
                             f"{figures['won']:.0%} {'met' if met else 'NOT met'}")
        # The game-mode targets of self-play, in whole games: the robot's safeties are played
        # against the opponent, not (as in racks with --game) left for the robot's next visit.
        figures["targets"] = _targets(figures["robot"], figures["opponent_side"])
    if args.json:
        print(json.dumps(figures))
        return 0
    r, o = figures["robot"], figures["opponent_side"]
    played = figures["games"]
    print(f"selfplay: {played} games against {args.opponent}, seed {args.seed}; the break "
          f"alternates; played in {args.world}"
          + (f" ({figures['world_errors']} shots pooltool failed on)"
             if figures["world_errors"] else "")
          + (f"; interrupted after {played} of {args.games} games"
             if figures["interrupted"] else ""))  # fmt: skip
    print(f"games won by the robot: {figures['won_games']} of {played} "
          f"({figures['won']:.0%}); lost {figures['lost_games']}, abandoned "
          f"{figures['abandoned']}; the breaking side won {figures['breaker_won']:.0%}")
    rows = [("shots", "shots", "{:d}"), ("pot attempts", "pot_attempts", "{:d}"),
            ("pot success (of attempts)", "pot_success", "{:.1%}"),
            ("  predicted by the planner", "predicted_pot_success", "{:.1%}"),
            ("safeties", "safeties_per_shot", "{:.1%}"), ("visits", "visits", "{:d}"),
            ("balls per visit", "balls_per_visit", "{:.2f}"), ("fouls", "fouls", "{:d}"),
            ("fouls per shot", "fouls_per_shot", "{:.1%}"), ("scratches", "scratches", "{:d}"),
            ("scratches per shot", "scratches_per_shot", "{:.1%}"),
            ("visits with ball in hand", "ball_in_hand", "{:d}"),
            ("  first shot potted", "ball_in_hand_pot_rate", "{:.0%}"),
            ("  left where it lay: potted", "left_where_it_lies_pot_rate", "{:.0%}"),
            ("tables with no shot", "no_shot", "{:d}"), ("games won", "won", "{:d}"),
            ("games won breaking", "won_breaking", "{:d}")]  # fmt: skip
    print(f"{'':28}{'robot':>12}{'opponent':>12}")
    for label, key, fmt in rows:
        cells = ["-" if f[key] is None else fmt.format(f[key]) for f in (r, o)]
        print(f"{label:28}{cells[0]:>12}{cells[1]:>12}")
    print(f"wall time, s: {figures['seconds']:.0f}")
    if "target" in figures:
        print(figures["target"])
    for line in figures.get("targets", {}).values():
        print(line)
    return 0


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM (``kill PID``) stops a long run like Ctrl-C: the games finished are printed."""
    def interrupt(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: leave SIGTERM as it is
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _log_game(shooter, out, turn, match) -> None:
    print(f"{shooter}: pots {turn['pocketed']}, {turn['reason']}, "
          f"turn to {match.turn}, ball in hand {match.ball_in_hand}, robot's group "
          f"{match.group}" + (f", result {match.result}" if match.result else ""),
          file=sys.stderr)
