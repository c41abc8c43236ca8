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
    the players' model by that relative σ (:func:`physics.noise.model_variant`)."""
    stats = {p: Stats(p) for p in players}
    for k in range(racks):
        table = noise.model_variant(params, model_error, np.random.default_rng([seed, k, 99]))
        start = break_rack(table, np.random.default_rng([seed, k]))
        for j, player in enumerate(players):
            t0 = time.perf_counter()
            play_rack(start, player, params, np.random.default_rng([seed, k, j + 1]),
                      stats[player], log, table, practice)  # fmt: skip
            stats[player].seconds += time.perf_counter() - t0
    return stats
