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

from physics import position, robot, rules, table_state
from physics.game import GameRecord
from physics.params import Params

MAX_SHOTS = 40  # shots per rack before it is abandoned
BREAK_AIM_SPREAD = 4.0  # the break's aim error, in multiples of noise.angle_deg
RACK_GAP = 0.0002  # m between neighbouring racked balls


def _simulate(balls, angles, speeds, params):
    """A shot really played: in the current world (:mod:`physics.worlds`; poolbot's simulator
    unless ``selfplay --world`` chose another)."""
    from physics import worlds

    return worlds.play(balls, angles, speeds, params)


def foot_spot(params: Params) -> np.ndarray:
    return np.array([0.75 * params.table.length, 0.5 * params.table.width])


def head_spot(params: Params) -> np.ndarray:
    return np.array([0.25 * params.table.length, 0.5 * params.table.width])


def rack(params: Params, rng: np.random.Generator) -> np.ndarray:
    """A racked table ``(16, 2)``: triangle apex on the foot spot, the cue ball behind the head
    string."""
    R = params.ball.radius
    d = 2 * R + RACK_GAP
    apex = foot_spot(params)
    spots = []
    for row in range(5):
        for k in range(row + 1):
            spots.append(apex + [row * d * math.sqrt(3) / 2, (k - row / 2) * d])
    spots = np.array(spots)
    middle, corners = 4, (10, 14)  # row 3 centre; the back row's ends
    order = [b for b in range(1, 16) if b != 8]
    rng.shuffle(order)
    solid = next(b for b in order if b < 8)
    stripe = next(b for b in order if b > 8)
    rest = [b for b in order if b not in (solid, stripe)]
    ids = np.zeros(15, int)
    ids[middle] = 8
    a, b = (solid, stripe) if rng.random() < 0.5 else (stripe, solid)
    ids[corners[0]], ids[corners[1]] = a, b
    free = [i for i in range(15) if i not in (middle, *corners)]
    ids[free] = rest
    balls = np.full((16, 2), np.nan)
    balls[ids] = spots
    balls[0] = head_spot(params) + [0.0, rng.uniform(-0.15, 0.15) * params.table.width]
    return balls


def free_spot(balls: np.ndarray, near: np.ndarray, params: Params) -> np.ndarray:
    """The free point nearest ``near`` (spiral search) where a ball fits."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    others = balls[~np.isnan(balls[:, 0])]
    for r in np.arange(0.0, 0.5, 0.005):
        for a in np.linspace(0, 2 * math.pi, max(1, int(2 * math.pi * r / 0.005)), endpoint=False):
            p = np.asarray(near) + r * np.array([math.cos(a), math.sin(a)])
            inside = 1.5 * R <= p[0] <= L - 1.5 * R and 1.5 * R <= p[1] <= W - 1.5 * R
            if inside and (len(others) == 0 or
                           np.linalg.norm(others - p, axis=1).min() > 2 * R + 0.001):  # fmt: skip
                return p
    raise RuntimeError("no free spot on the table")


def random_layout(
    rng: np.random.Generator, params: Params, solids: int = 5, stripes: int = 5, eight=True
) -> np.ndarray:
    """A seeded mid-game table: the cue ball, ``solids`` solids, ``stripes`` stripes and the eight
    at random non-overlapping places (at least a few mm from each other and the cushions)."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    ids = [0, *rng.choice(7, solids, replace=False) + 1, *rng.choice(7, stripes, replace=False) + 9]
    if eight:
        ids.append(8)
    balls = np.full((16, 2), np.nan)
    placed: list[np.ndarray] = []
    for b in ids:
        while True:
            p = rng.uniform([R + 0.005, R + 0.005], [L - R - 0.005, W - R - 0.005])
            if table_state.in_pocket(*p, params) >= 0 or _near_pocket(p, params):
                continue
            if all(np.linalg.norm(p - q) > 2 * R + 0.005 for q in placed):
                break
        placed.append(p)
        balls[b] = p
    return balls


def _near_pocket(p: np.ndarray, params: Params) -> bool:
    aims = position.pocket_aims(params)[0]
    return bool((np.linalg.norm(aims - p, axis=1) < 2.5 * params.ball.radius).any())


def respot(balls: np.ndarray, params: Params) -> np.ndarray:
    """Put a pocketed cue ball back on the head spot (nearest free point)."""
    balls = balls.copy()
    if np.isnan(balls[0, 0]):
        balls[0] = free_spot(balls, head_spot(params), params)
    return balls


def break_rack(params: Params, rng: np.random.Generator) -> np.ndarray:
    """Rack and break with noise; the table after the break (cue ball and eight re-spotted)."""
    balls = rack(params, rng)
    apex = foot_spot(params)
    aim = math.atan2(apex[1] - balls[0, 1], apex[0] - balls[0, 0])
    aim += math.radians(params.noise.angle_deg * BREAK_AIM_SPREAD) * rng.standard_normal()
    speed = params.power_speed(3) * (1 + params.noise.speed_rel * rng.standard_normal())
    out = _simulate(balls, aim, speed, params)
    after = out.final[0].copy()
    if np.isnan(after[8, 0]):
        after[8] = free_spot(after, foot_spot(params), params)
    return respot(after, params)


def observe(balls: np.ndarray, params: Params, rng: np.random.Generator) -> np.ndarray:
    """The table as the robot sees it: each ball displaced by the position noise (a valid state;
    where the noise would make one invalid, the true state)."""
    seen = balls + params.noise.position * rng.standard_normal(balls.shape)
    R, L, W = params.ball.radius, params.table.length, params.table.width
    seen[:, 0] = np.clip(seen[:, 0], R, L - R)
    seen[:, 1] = np.clip(seen[:, 1], R, W - R)
    try:
        return table_state.validate(seen, params)
    except Exception:  # noqa: BLE001 - any invalid noisy view falls back to the truth
        return balls


CUT_FRACTIONS = (0.0, 0.3, -0.3, 0.6, -0.6, 0.85, -0.85)  # baseline's fallback contact offsets


def baseline_shot(
    balls: np.ndarray, group: str, params: Params
) -> tuple[float, int, str] | None:
    """The baseline's shot (angle, power, intent): easiest straight-in pot (``"pot"``); else a
    safe contact (``"safety"``) with the
    nearest legal ball whose straight cue-ball path meets it first (full, then ever thinner
    cuts, ``CUT_FRACTIONS`` of the widest); None when the robot can take none of these."""
    game_rules = rules.get("eight_ball")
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

    game_rules = rules.get("eight_ball")
    game = GameRecord()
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
        aim = angle + math.radians(params.noise.angle_deg) * rng.standard_normal()
        speed = params.power_speed(power) * (1 + params.noise.speed_rel * rng.standard_normal())
        out = _simulate(balls, aim % (2 * math.pi), max(speed, 0.0), table or params)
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
        game.observe(after if not np.isnan(after[0, 0]) else respot(after, params),
                     shooter="robot", foul=bool(v.foul[0]))  # fmt: skip
        if log:
            log(player, out, v, game, intent)
        balls = respot(after, params)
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
    target = cue + rng.uniform(-0.3, 0.3, 2)
    target = np.clip(target, 0.1, [params.table.length - 0.1, params.table.width - 0.1])
    balls[0] = free_spot(balls, target, params)
    return balls


def run(racks: int, seed: int, params: Params, players=("planner", "baseline"), log=None,
        model_error: float = 0.0, practice: bool = True):  # fmt: skip
    """Play ``racks`` racks with each player from the same breaks; ``{player: Stats}``. With
    ``model_error`` each rack is played on a table whose frictions and restitutions differ from
    the players' model by that relative σ (:func:`physics.planner.model_variant`)."""
    from physics.planner import model_variant

    stats = {p: Stats(p) for p in players}
    for k in range(racks):
        table = model_variant(params, model_error, np.random.default_rng([seed, k, 99]))
        start = break_rack(table, np.random.default_rng([seed, k]))
        for j, player in enumerate(players):
            t0 = time.perf_counter()
            play_rack(start, player, params, np.random.default_rng([seed, k, j + 1]),
                      stats[player], log, table, practice)  # fmt: skip
            stats[player].seconds += time.perf_counter() - t0
    return stats
