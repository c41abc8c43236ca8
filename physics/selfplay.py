"""Self-play: 8-ball racks played in simulation by the planner and by a simple baseline.

Each rack is racked (triangle on the foot spot, the eight in the middle, a solid and a stripe in
the back corners), broken with noise (power 3 at the apex from the head string), and then
played from the same post-break table by each player in turn:

- ``planner``: :func:`physics.planner.plan` on the table as the robot sees it, in practice mode
  (``planner.practice``: the table comes back after a miss, so a shot that pots nothing is a
  position shot, not a safety);
- ``baseline``: straight-in ghost-ball aiming at the easiest pot
  (:func:`physics.position.easiest_pot`), power 2, no simulation; with no straight pot it
  strikes the nearest legal ball its straight path meets first (full, else a cut).

Every shot is executed on the true table with the noise model (aim σ ``noise.angle_deg``, speed
σ ``noise.speed_rel``); the player sees each ball displaced by σ ``noise.position`` (the table
state's error). A *visit* is a run of shots that ends at the first shot that does not succeed.
Every shot has an intent: a *pot attempt* is a shot that, as aimed, pots an own ball (or wins);
a *safety* (or position shot) pots nothing as aimed (the planner plays one where no pot is
worth its risk; the baseline where it finds no straight pot). Pot success is counted
over the attempts; fouls and scratches over every shot.
A player keeps the table between visits (practice play, so the statistics are the player's
alone); a pocketed cue ball is put back on the head spot (the nearest free point), a table
with no shot ends the visit. A rack ends when the eight goes down (won or lost) or after
``MAX_SHOTS``. The eight pocketed on the break is re-spotted on the foot spot.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from physics import layouts, noise, position, robot, rules, table_state
from physics.errors import BadInput
from physics.game import GameRecord
from physics.params import Params

MAX_SHOTS = 40  # shots per rack before it is abandoned
BREAK_AIM_SPREAD = 4.0  # the break's aim error, in multiples of noise.angle_deg
NUDGE_REACH = 0.3  # m: how far a cue ball with no shot may be moved (each axis)
NUDGE_MARGIN = 0.1  # m: ... and how far from the cushions it lands


def _simulate(balls, angles, speeds, params):
    """A shot really played: in the current world (:mod:`physics.worlds`; poolbot's simulator
    unless ``selfplay --world`` chose another)."""
    from physics import worlds

    return worlds.play(balls, angles, speeds, params)


def break_rack(params: Params, rng: np.random.Generator) -> np.ndarray:
    """Rack and break with noise; the table after the break (cue ball and eight re-spotted)."""
    balls = layouts.rack(params, rng)
    apex = layouts.foot_spot(params)
    aim = math.atan2(apex[1] - balls[0, 1], apex[0] - balls[0, 0])
    aim, speed = noise.executed(aim, params.power_speed(3), params.noise, rng,
                                aim_scale=BREAK_AIM_SPREAD)  # fmt: skip
    after = _simulate(balls, aim, speed, params).final[0].copy()
    final_ball = rules.get(params.planner.game).FINAL_BALL
    after = layouts.respot(after, final_ball, layouts.foot_spot(params), params)
    return layouts.respot_cue(after, params)


def observe(balls: np.ndarray, params: Params, rng: np.random.Generator) -> np.ndarray:
    """The table as the robot sees it: each ball displaced by the position noise
    (:func:`physics.noise.perturbed`); where that leaves a ball in a pocket's mouth, the true
    state."""
    seen = noise.perturbed(balls, params.noise.position, rng, params)
    try:
        return table_state.validate(seen, params)
    except BadInput:  # an invalid noisy view falls back to the truth
        return balls


CUT_FRACTIONS = (0.0, 0.3, -0.3, 0.6, -0.6, 0.85, -0.85)  # baseline's fallback contact offsets


def baseline_shot(
    balls: np.ndarray, group: str, params: Params
) -> tuple[float, int, str] | None:
    """The baseline's shot (angle, power, intent): easiest straight-in pot (``"pot"``); else a
    safe contact (``"safety"``) with the
    nearest legal ball whose straight cue-ball path meets it first (full, then ever thinner
    cuts, ``CUT_FRACTIONS`` of the widest); None when the robot can take none of these."""
    game_rules = rules.get(params.planner.game)
    legal = game_rules.targets(~np.isnan(balls[:, 0]), group)
    if not legal:
        return None
    b, _, angle, _ = position.easiest_pot(balls, legal, params)
    if b >= 0:
        return angle, 2, "pot"
    R = params.ball.radius
    ids = sorted(legal, key=lambda i: np.linalg.norm(balls[i] - balls[0]))
    for f in CUT_FRACTIONS:
        for i in ids:
            d = balls[i] - balls[0]
            dist = float(np.linalg.norm(d))
            angle = (math.atan2(d[1], d[0]) + math.asin(min(1.0, f * 2 * R / dist))) % (2 * math.pi)
            if (
                first_hit(balls, angle, params) == i
                and robot.feasible(balls, np.array([angle]), params)[0]
            ):
                return angle, 2, "safety"
    return None


def first_hit(balls: np.ndarray, angle: float, params: Params) -> int:
    """The ball the cue ball sent straight at ``angle`` touches first (cushions ignored), -1
    for none."""
    u = np.array([math.cos(angle), math.sin(angle)])
    rel = balls[1:] - balls[0]
    along = rel @ u
    across2 = (rel * rel).sum(axis=1) - along**2
    reach2 = (2 * params.ball.radius) ** 2
    with np.errstate(invalid="ignore"):
        t = along - np.sqrt(np.maximum(reach2 - across2, 0.0))
        hit = (across2 < reach2) & (along > 0)
    t = np.where(hit, t, np.inf)
    k = int(np.argmin(t))
    return k + 1 if np.isfinite(t[k]) else -1


@dataclass
class Stats:
    """One player's totals over the racks."""

    name: str
    shots: int = 0
    successes: int = 0  # shots that pot an own ball (or win) legally, whatever their intent
    attempts: int = 0  # shots aimed to pot (as aimed, the shot pots an own ball or wins)
    attempt_successes: int = 0
    fouls: int = 0
    scratches: int = 0
    balls: int = 0  # own-group balls (and the winning eight) pocketed by legal shots
    visits: int = 0
    racks: int = 0
    won: int = 0
    lost: int = 0
    cleared_in_one: int = 0
    no_shot: int = 0
    seconds: float = 0.0
    plan_seconds: list[float] = field(default_factory=list)
    predicted: list[float] = field(default_factory=list)  # the planner's success probability

    def to_json(self) -> dict:
        n = max(self.shots, 1)
        return {
            "player": self.name,
            "racks": self.racks,
            "shots": self.shots,
            "pot_attempts": self.attempts,
            "pot_success": self.attempt_successes / max(self.attempts, 1),
            "success_per_shot": self.successes / n,
            "safeties_per_shot": (self.shots - self.attempts) / n,
            "fouls_per_shot": self.fouls / n,
            "scratches_per_shot": self.scratches / n,
            "balls_per_visit": self.balls / max(self.visits, 1),
            "cleared_in_one_visit": self.cleared_in_one / max(self.racks, 1),
            "won": self.won,
            "lost": self.lost,
            "visits": self.visits,
            "no_shot": self.no_shot,
            "seconds": self.seconds,
            "median_plan_seconds": float(np.median(self.plan_seconds)) if self.plan_seconds
            else None,
            "predicted_pot_success": float(np.mean(self.predicted)) if self.predicted else None,
        }  # fmt: skip


def play_rack(
    start: np.ndarray, player: str, params: Params, rng: np.random.Generator, stats: Stats,
    log=None, table: Params | None = None, practice: bool = True,
) -> None:  # fmt: skip
    """Play one rack from the post-break table ``start`` and add to ``stats``; shots are played
    on the physics of ``table`` (default ``params``: the model is exact). ``practice=False``:
    the planner plans in game mode (a miss hands the table over: safeties allowed), though the
    player still keeps the table."""
    from physics.planner import plan

    game_rules = rules.get(params.planner.game)
    game = GameRecord(rules=params.planner.game)
    balls = start.copy()
    alone = params.with_values({"planner": {"practice": practice}})  # practice: it comes back
    game.observe(balls)
    visit_balls = 0
    visits = 0
    new_visit = True
    for _ in range(MAX_SHOTS):
        seen = observe(balls, params, rng)
        t0 = time.perf_counter()
        if player == "planner":
            p = plan(seen, game.group, alone, paths=False)
            choice = None if p.shot is None else (p.shot.angle, p.shot.power, p.intent)
        else:
            choice = baseline_shot(seen, game.group, params)
        stats.plan_seconds.append(time.perf_counter() - t0)
        if new_visit:
            visits += 1
            new_visit = False
        if player == "planner" and choice is not None and choice[2] == "pot":
            stats.predicted.append(p.success_probability)
        if choice is None:
            stats.no_shot += 1
            new_visit = True
            balls = _nudge_cue(balls, params, rng)
            continue
        angle, power, intent = choice
        aim, speed = noise.executed(angle, params.power_speed(power), params.noise, rng)
        out = _simulate(balls, aim, speed, table or params)
        present = ~np.isnan(balls[:, 0])
        v = game_rules.judge(out, present, game.group, params)
        stats.shots += 1
        stats.attempts += intent == "pot"
        stats.fouls += int(v.foul[0])
        stats.scratches += int(v.scratch[0])
        after = out.final[0].copy()
        if v.success[0]:
            stats.successes += 1
            stats.attempt_successes += intent == "pot"
            visit_balls += int(v.own_pots[0]) + int(v.win[0])
        balls = layouts.respot_cue(after, params)
        game.observe(balls, shooter="robot", foul=bool(v.foul[0]))
        if log:
            log(player, out, v, game, intent)
        if game.result is not None:
            break
        if not v.success[0]:
            new_visit = True
    stats.balls += visit_balls
    stats.visits += visits
    stats.racks += 1
    stats.won += game.result == "won"
    stats.lost += game.result == "lost"
    stats.cleared_in_one += visits == 1 and game.result == "won"


def _nudge_cue(balls: np.ndarray, params: Params, rng: np.random.Generator) -> np.ndarray:
    """With no shot the player may not pass in practice play: the cue ball is moved to a random
    free spot (like ball in hand), so the rack goes on."""
    balls = balls.copy()
    cue = balls[0].copy()
    balls[0] = np.nan
    target = cue + rng.uniform(-NUDGE_REACH, NUDGE_REACH, 2)
    far = [params.table.length - NUDGE_MARGIN, params.table.width - NUDGE_MARGIN]
    return layouts.respot(balls, 0, np.clip(target, NUDGE_MARGIN, far), params)


def run(racks: int, seed: int, params: Params, players=("planner", "baseline"), log=None,
        model_error: float = 0.0, practice: bool = True):  # fmt: skip
    """Play ``racks`` racks with each player from the same breaks; ``{player: Stats}``. With
    ``model_error`` each rack is played on a table whose frictions and restitutions differ from
    the players' model by that relative σ (:func:`physics.noise.model_variant`). Interrupted
    (KeyboardInterrupt), the figures of the racks every player finished (``Stats.racks``)."""
    stats = {p: Stats(p) for p in players}
    for k in range(racks):
        before = copy.deepcopy(stats)
        try:
            table = noise.model_variant(params, model_error, np.random.default_rng([seed, k, 99]))
            start = break_rack(table, np.random.default_rng([seed, k]))
            for j, player in enumerate(players):
                t0 = time.perf_counter()
                play_rack(start, player, params, np.random.default_rng([seed, k, j + 1]),
                          stats[player], log, table, practice)  # fmt: skip
                stats[player].seconds += time.perf_counter() - t0
        except KeyboardInterrupt:  # Ctrl-C (or SIGTERM, see the CLI): the racks finished count
            return before
    return stats


# --- whole games against an opponent (``poolbot selfplay --games N --opponent ...``) -----------

MAX_GAME_SHOTS = 150  # shots per game before it is abandoned (counted as neither's)
OPPONENTS = ("baseline", "self")


@dataclass
class Side:
    """One side's totals over whole games (``robot`` the planner, ``opponent`` the other)."""

    name: str
    player: str  # "planner" or "baseline"
    shots: int = 0
    fouls: int = 0
    scratches: int = 0
    balls: int = 0  # own-group balls (and the winning eight) pocketed by legal shots
    visits: int = 0
    ball_in_hand: int = 0  # visits begun with ball in hand
    in_hand_pots: int = 0  # ... whose first shot potted
    lie_shots: int = 0  # the same visits played instead from where the cue ball lay (planner)
    lie_pots: int = 0  # ... whose shot potted
    no_shot: int = 0
    won: int = 0
    broke: int = 0
    won_breaking: int = 0
    attempts: int = 0  # shots (not the break) that, as aimed, pot an own ball or win
    attempt_successes: int = 0  # ... that succeeded (a legal pot: the visit goes on)
    predicted: float = 0.0  # the sum of the planner's success probabilities of its attempts
    safeties: int = 0  # shots that pot nothing as aimed (a safety, or the baseline's contact)

    def add(self, other: Side) -> None:
        """Add ``other``'s counts (one game's) to these."""
        for name in self.__dataclass_fields__:
            if name not in ("name", "player"):
                setattr(self, name, getattr(self, name) + getattr(other, name))

    def to_json(self) -> dict:
        n = max(self.shots, 1)
        return {"player": self.player, "shots": self.shots, "fouls": self.fouls,
                "fouls_per_shot": self.fouls / n, "scratches": self.scratches,
                "balls": self.balls, "visits": self.visits,
                "balls_per_visit": self.balls / max(self.visits, 1),
                "ball_in_hand": self.ball_in_hand,
                "ball_in_hand_pot_rate": self.in_hand_pots / max(self.ball_in_hand, 1),
                "left_where_it_lies": self.lie_shots,
                "left_where_it_lies_pot_rate": (self.lie_pots / self.lie_shots
                                                if self.lie_shots else None),
                "no_shot": self.no_shot, "won": self.won, "broke": self.broke,
                "won_breaking": self.won_breaking, "pot_attempts": self.attempts,
                "pot_success": self.attempt_successes / max(self.attempts, 1),
                "predicted_pot_success": (self.predicted / self.attempts
                                          if self.attempts and self.player == "planner"
                                          else None),
                "safeties": self.safeties, "safeties_per_shot": self.safeties / n,
                "scratches_per_shot": self.scratches / n}  # fmt: skip


def _game_shot(player: str, seen: np.ndarray, group: str, params: Params, match, placing: bool):
    """The shot of ``player`` on the table it sees: ``(angle, power, place or None, intent,
    predicted success or None)`` or None."""
    from physics.planner import plan

    if player == "planner":
        p = plan(seen, group, params, paths=False, ball_in_hand=placing,
                 kitchen=placing and match.kitchen)  # fmt: skip
        if p.shot is None:
            return None
        return (p.shot.angle, p.shot.power, None if p.place is None else np.array(p.place),
                p.intent, p.success_probability)  # fmt: skip
    if placing:  # the baseline leaves the cue ball where it lies (the head spot if pocketed)
        spot = seen[0] if not np.isnan(seen[0, 0]) else layouts.head_spot(params)
        if match.kitchen and spot[0] > params.table.length / 4:
            spot = layouts.head_spot(params)
        spot = layouts.cue_free_spot(seen, spot, params)
        seen = seen.copy()
        seen[0] = spot
        shot = baseline_shot(seen, group, params)
        return None if shot is None else (shot[0], shot[1], spot, shot[2], None)
    shot = baseline_shot(seen, group, params)
    return None if shot is None else (shot[0], shot[1], None, shot[2], None)


def _lie_pots(seen: np.ndarray, balls: np.ndarray, group: str, params: Params,
              table: Params, match, rng: np.random.Generator) -> bool:
    """The counterfactual of a planner's ball in hand: the shot it would plan and play (with
    its own noise draw, so the game itself is unchanged) leaving the cue ball where it lies
    (its nearest free spot to the head spot when pocketed, or when behind the head string is
    required and it lies beyond); whether that shot pots."""
    from physics.match import Outcome
    from physics.planner import plan

    spot = balls[0] if not np.isnan(balls[0, 0]) else layouts.head_spot(params)
    if match.kitchen and spot[0] > params.table.length / 4:
        spot = layouts.head_spot(params)
    lie = balls.copy()
    lie[0] = layouts.cue_free_spot(balls, spot, params)
    view = seen.copy()
    view[0] = lie[0]
    p = plan(view, group, params, paths=False)
    if p.shot is None:
        return False
    aim, speed = noise.executed(p.shot.angle, params.power_speed(p.shot.power), params.noise, rng)
    out = Outcome.of(_simulate(lie, aim, speed, table))
    game_rules = rules.get(match.rules)
    v = game_rules.judge(out.batch(), ~np.isnan(lie[:, 0]), group, params)
    return bool(v.success[0])


def play_game(players: dict, breaker: str, params: Params, rng: np.random.Generator,
              sides: dict, table: Params | None = None, log=None,
              lie_rng: np.random.Generator | None = None) -> str | None:  # fmt: skip
    """One whole game of the robot (``players["robot"]``) against the opponent, ``breaker``
    breaking, through :class:`physics.match.Match`: the break, fouls with ball in hand (behind
    the head string after a break scratch), groups, the eight. Shots are played with the noise
    model on the physics of ``table`` (default ``params``); each player sees the table with the
    position noise. Every planner visit with ball in hand is also planned and played (on the
    side, with ``lie_rng``) from where the cue ball lay, for the placement's worth. Returns the
    result from the robot's side, None when abandoned."""
    from physics.match import Match, Outcome

    table = table or params
    match = Match(rules=params.planner.game, breaker=breaker)
    sides[breaker].broke += 1
    balls = layouts.rack(params, rng)
    apex = layouts.foot_spot(params)
    aim = math.atan2(apex[1] - balls[0, 1], apex[0] - balls[0, 0])
    aim, speed = noise.executed(aim, params.power_speed(3), params.noise, rng,
                                aim_scale=BREAK_AIM_SPREAD)  # fmt: skip
    final_ball = rules.get(params.planner.game).FINAL_BALL
    shooter, placing, new_visit = breaker, False, False
    lie_rng = lie_rng or np.random.default_rng(7)  # the counterfactual's noise
    sides[breaker].visits += 1
    for k in range(MAX_GAME_SHOTS):
        if k:  # the break is aimed above
            shooter = match.turn
            placing = match.ball_in_hand == shooter
            seen = observe(balls, params, rng) if not np.isnan(balls[0, 0]) else balls
            choice = _game_shot(players[shooter], seen, match.group_of(shooter), params, match,
                                placing)  # fmt: skip
            side = sides[shooter]
            if new_visit:
                side.visits += 1
                side.ball_in_hand += placing
                if placing and players[shooter] == "planner":
                    side.lie_shots += 1
                    side.lie_pots += _lie_pots(seen, balls, match.group_of(shooter), params,
                                               table, match, lie_rng)  # fmt: skip
            if choice is None:  # no legal shot: a foul, the other player has ball in hand
                side.no_shot += 1
                side.fouls += 1
                match.ball_in_hand_to(other_player(shooter))
                new_visit = True
                continue
            angle, power, place, intent, predicted = choice
            side.attempts += intent == "pot"
            side.safeties += intent != "pot"
            if intent == "pot" and predicted is not None:
                side.predicted += predicted
            if place is not None:
                balls = balls.copy()
                balls[0] = place
            aim, speed = noise.executed(angle, params.power_speed(power), params.noise, rng)
        out = _simulate(balls, aim, speed, table)
        turn = match.shot(shooter, balls, Outcome.of(out), params)
        side = sides[shooter]
        side.shots += 1
        side.fouls += int(turn["foul"])
        side.scratches += int(turn["scratch"])
        if k and new_visit and placing:
            side.in_hand_pots += int(turn["success"])
        if k and intent == "pot":
            side.attempt_successes += int(turn["success"])
        side.balls += turn.get("own_pots", 0)
        if log:
            log(shooter, out, turn, match)
        balls = out.final[0].copy()
        if turn.get("respot"):
            balls = layouts.respot(balls, final_ball, layouts.foot_spot(params), params)
        if match.over:
            break
        new_visit = match.turn != shooter
    result = match.result
    if result is not None:
        winner = "robot" if result == "won" else "opponent"
        sides[winner].won += 1
        sides[winner].won_breaking += winner == breaker
    return result


def other_player(player: str) -> str:
    return "opponent" if player == "robot" else "robot"


def run_games(games: int, seed: int, params: Params, opponent: str = "baseline", log=None,
              model_error: float = 0.0) -> dict:  # fmt: skip
    """Play ``games`` whole games of the planner against ``opponent`` (``baseline`` or
    ``self``), the break alternating (the robot breaks the even games); the figures as
    ``{"games", "won", "lost", "abandoned", "breaker_won", "robot": {...}, "opponent": {...}}``.
    The planner plays in game mode (``planner.practice`` off: a miss hands the table over).
    Interrupted (KeyboardInterrupt), it stops and gives the figures of the games played to the
    end (``"games"`` of ``"asked"``, ``"interrupted": true``); the game in play is dropped."""
    if opponent not in OPPONENTS:
        raise BadInput(f"unknown opponent {opponent!r}", hint=f"use one of {', '.join(OPPONENTS)}")
    game_params = params.with_values({"planner": {"practice": False}})
    players = {"robot": "planner", "opponent": "planner" if opponent == "self" else "baseline"}
    sides = {name: Side(name, player) for name, player in players.items()}
    results = []
    t0 = time.perf_counter()
    interrupted = False
    for g in range(games):
        table = noise.model_variant(params, model_error, np.random.default_rng([seed, g, 99]))
        breaker = "robot" if g % 2 == 0 else "opponent"
        game_sides = {name: Side(name, side.player) for name, side in sides.items()}
        try:
            result = play_game(players, breaker, game_params, np.random.default_rng([seed, g]),
                               game_sides, table, log, np.random.default_rng([seed, g, 7]))
        except KeyboardInterrupt:  # Ctrl-C (or SIGTERM, see the CLI): the games finished count
            interrupted = True
            break
        results.append(result)
        for name, side in sides.items():
            side.add(game_sides[name])
    played = len(results)
    finished = sum(r is not None for r in results)
    breaker_won = sides["robot"].won_breaking + sides["opponent"].won_breaking
    return {
        "games": played, "asked": games, "interrupted": interrupted,
        "seed": seed, "opponent": opponent,
        "won": sides["robot"].won / max(played, 1),
        "won_games": sides["robot"].won, "lost_games": sides["opponent"].won,
        "abandoned": played - finished,
        "breaker_won": breaker_won / max(finished, 1),
        "robot": sides["robot"].to_json(), "opponent_side": sides["opponent"].to_json(),
        "seconds": time.perf_counter() - t0,
    }  # fmt: skip
