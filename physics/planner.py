"""The shot planner (the seed's InferenceEngine): table state + group → the shot to take, and why.

``plan(balls, group, params, game)`` runs four stages, each batched through the simulator:

1. **Sweep.** Every cue-ball direction at ``planner.angle_step_deg`` (default 0.25°, 1440 angles)
   plus the exact ghost-ball direction of every (legal ball, pocket), each at the three powers.
   Shots the robot cannot take (``physics.robot``) are dropped before simulating (the simulator
   takes any batch size without recompiling, so the batch is not padded). Each shot is judged
   by the game's rules (``physics.rules``) into a score.
2. **Robustness.** The ``robust_top`` best legal candidates (ranked by their score blended with
   the score of their angular neighbourhood, at least ``robust_separation_deg`` apart) are
   re-simulated ``robust_samples`` times each under the execution noise of ``params.noise``,
   aim error σ_a and speed error on each. The table state itself is known to σ_p per ball
   (``noise.position``): the samples are spread over ``ROBUST_TABLES`` table states drawn
   around the observed one (:func:`perturbed`), one simulator call each, so an object ball, a
   blocker or a kissed ball a millimetre off is part of the estimate.
   Besides them, the ``robust_safeties`` best *safeties* (legal shots that pot nothing as
   aimed, ranked by the table they leave the opponent) are re-simulated the same way.
3. **Position play.** Every noisy sample that pots and keeps the visit going adds
   ``weight_position ×`` the cheap next-shot chance from where its cue ball stopped
   (``physics.position``); every sample that ends the visit subtracts
   ``weight_opponent_table ×`` the opponent's chance from where the balls stopped (1 after a
   foul: ball in hand). The shot with the best expected score wins (ties: the higher success
   probability), except that a pot attempt below ``min_pot_chance`` gives way to the best
   safety where one fouls at most ``SAFE_FOUL`` of the time; the runners-up are reported as
   alternatives.
4. **Confirmation.** The best of many noisy estimates is optimistic (the winner's curse): the
   ``confirm_top`` finalists, and the best safety, are simulated again on ``confirm_samples``
   fresh samples and table states, and only those fresh figures rank them.

Then the chosen shot is simulated once more with paths, for drawing.

Decisions: a table with no legal shot (every shot the robot can take fouls, or no ball to play)
gives a :class:`Plan` whose ``shot`` is None, with a ``message`` and a ``hint`` — not an error,
as the input was valid (seed §8.2.2: the PC then does not answer the µC). A plan's ``intent``
is ``"pot"`` or ``"safety"`` (a shot that pots nothing as aimed and pots under noise less than
``SAFETY_MAX_CHANCE`` of the time); with no pot worth its risk, the safety is proposed. With
``planner.practice`` the robot plays alone: a shot that ends the visit without a foul is valued
by the robot's own next pot (a position shot), not by the opponent's. Noise samples are
seeded by ``planner.seed``, so a plan is repeatable.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from physics import position, robot, rules, table_state
from physics.errors import BadInput
from physics.params import Params

SAFETY_MAX_CHANCE = 0.2  # a shot that pots nothing as aimed is a safety if it pots less often
SAFE_FOUL = 0.1  # a safety that fouls more often than this does not displace a long-odds pot
ROBUST_TABLES = 4  # table states sampled around the observed one for the robustness stage

NO_SHOT_HINT = (
    "no shot will be sent: move the cue ball or press cancel; check the table state "
    "(lighting, obstructions) if balls are missing or misplaced"
)


@dataclass
class Plan:
    """A planned shot and its reasons (``to_json`` gives the HTTP API's plan object)."""

    shot: robot.Shot | None
    score: float | None
    success_probability: float
    predicted: dict | None
    balls: np.ndarray
    group: str
    on_eight: bool
    paths: dict | None = None
    alternatives: list[dict] = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)
    message: str = ""
    hint: str = ""
    intent: str = "pot"  # "pot": the shot as aimed pots; "safety": it only plays the table safe
    opponent_value: float = 0.0  # mean opponent's next-pot chance where the visit ends
    position_value: float = 0.0  # mean value of the robot's next shot where the visit goes on

    def to_json(self) -> dict:
        return {
            "shot": self.shot.to_json() if self.shot else None,
            "score": self.score,
            "success_probability": self.success_probability,
            "predicted": self.predicted,
            "paths": self.paths,
            "alternatives": self.alternatives,
            "balls": table_state.to_json(self.balls),
            "group": self.group,
            "on_eight": self.on_eight,
            "timings": self.timings,
            "counts": self.counts,
            "message": self.message,
            "hint": self.hint,
            "intent": self.intent,
            "opponent_value": self.opponent_value,
            "position_value": self.position_value,
        }


def _simulate(balls, angles, speeds, params, paths=False):
    from physics import simulate

    return simulate(balls, angles, speeds, params, paths=paths)


def perturbed(balls: np.ndarray, sigma: float, rng, params: Params) -> np.ndarray:
    """A table state as it may really be, given the observed ``balls``: every ball displaced by
    σ ``sigma`` per axis and kept on the cloth; a pair the noise pushed into each other (closer
    than ``2R`` and than they were) keeps its observed centres."""
    R, L, W = params.ball.radius, params.table.length, params.table.width
    out = balls + sigma * rng.standard_normal(balls.shape)
    out[:, 0] = np.clip(out[:, 0], R, L - R)
    out[:, 1] = np.clip(out[:, 1], R, W - R)
    seen = np.linalg.norm(balls[:, None] - balls[None], axis=-1)
    for _ in range(16):
        d = np.linalg.norm(out[:, None] - out[None], axis=-1)
        bad = (d < np.minimum(2 * R, seen) - 1e-12) & ~np.eye(16, dtype=bool)
        bad = bad.any(axis=1)  # NaN rows (absent balls) compare False
        if not bad.any():
            break
        out[bad] = balls[bad]
    return out


def model_variant(params: Params, sigma: float, rng) -> Params:
    """``params`` with the cloth and cushion constants a real table never matches exactly
    (both frictions, both restitutions) each scaled by ``1 + sigma·N(0, 1)`` (restitutions kept
    below 1): one table as it may really be."""
    if sigma <= 0:
        return params
    ph = params.physics
    z = 1 + sigma * rng.standard_normal(4)
    return params.with_values({"physics": {
        "sliding_friction": max(ph.sliding_friction * z[0], 1e-4),
        "rolling_friction": max(ph.rolling_friction * z[1], 1e-5),
        "restitution_cushion": float(np.clip(ph.restitution_cushion * z[2], 0.1, 0.999)),
        "restitution_ball": float(np.clip(ph.restitution_ball * z[3], 0.1, 0.999)),
    }})  # fmt: skip


def _simulate_tables(tables, angles: np.ndarray, speeds: np.ndarray, models: list[Params]):
    """Simulate ``(K, S)`` noisy shots, sample ``s`` on ``tables[s % len(tables)]`` with the
    physics of ``models[s % len(tables)]`` (one simulator call per table); the outcome fields
    the rules and position play read, flat ``(K·S, …)`` in sample order."""
    K, S = angles.shape
    n = len(tables)
    order = np.arange(K * S).reshape(K, S)
    out = {}
    for t, (table, model) in enumerate(zip(tables, models, strict=True)):
        idx = order[:, t::n].ravel()
        if len(idx) == 0:
            continue
        sim = _simulate(table, angles.ravel()[idx], speeds.ravel()[idx], model)
        for name in ("final", "pocket", "first_contact", "cushion_after_contact"):
            v = np.asarray(getattr(sim, name))
            if name not in out:
                out[name] = np.zeros((K * S, *v.shape[1:]), v.dtype)
            out[name][idx] = v
    return SimpleNamespace(**out)


def _circular_smooth(values: np.ndarray, sigma_steps: float) -> np.ndarray:
    """Gaussian smoothing along the last (circular) axis."""
    half = max(1, int(math.ceil(3 * sigma_steps)))
    offsets = np.arange(-half, half + 1)
    kernel = np.exp(-0.5 * (offsets / max(sigma_steps, 1e-9)) ** 2)
    kernel /= kernel.sum()
    out = np.zeros_like(values)
    for k, w in zip(offsets, kernel, strict=True):
        out += w * np.roll(values, -k, axis=-1)
    return out


def _ghost_angles(balls: np.ndarray, legal: frozenset[int], params: Params) -> np.ndarray:
    """Cue-ball directions to the ghost ball of every (legal ball, existing pocket) whose cut is
    below 90°."""
    ids = sorted(legal)
    if not ids:
        return np.zeros(0)
    aims, _, _, present = position.pocket_aims(params)
    R = params.ball.radius
    obj = balls[ids][:, None, :]  # (B, 1, 2)
    u = aims[None] - obj
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    ghost = obj - 2 * R * u
    a = ghost - balls[0]
    cos_cut = (a * u).sum(-1) / np.maximum(np.linalg.norm(a, axis=-1), 1e-12)
    ok = present[None] & (cos_cut > 0)
    return np.mod(np.arctan2(a[..., 1], a[..., 0])[ok], 2 * math.pi)


def _predicted(sim, i: int) -> dict:
    fc = int(sim.first_contact[i])
    pocketed = [[int(b), int(p)] for b, p in enumerate(sim.pocket[i]) if p >= 0]
    return {
        "first_contact": fc if fc >= 0 else None,
        "pocketed": pocketed,
        "scratch": bool(sim.pocket[i][0] >= 0),
        "cushion_after_contact": bool(sim.cushion_after_contact[i]),
    }


def _paths_json(sim, balls: np.ndarray) -> dict:
    """Sampled paths of every ball that moves, cut at rest (or when pocketed)."""
    dt = float(sim.dt)
    track = np.asarray(sim.paths[0])  # (T, 16, 2)
    n = min(len(track), int(math.ceil(float(sim.rest_time[0]) / dt)) + 2)
    out = {}
    for b in np.flatnonzero(~np.isnan(balls[:, 0])):
        pts = track[:n, b]
        gone = np.flatnonzero(np.isnan(pts[:, 0]))
        pts = pts[: gone[0]] if len(gone) else pts
        if len(pts) and np.abs(pts - balls[b]).max() > 1e-6 or len(gone):
            out[str(int(b))] = np.round(pts, 5).tolist()
    return {"dt": dt, "balls": out}


def _no_shot(balls, group, on_eight, message, timings, counts) -> Plan:
    return Plan(
        shot=None, score=None, success_probability=0.0, predicted=None, balls=balls,
        group=group, on_eight=on_eight, timings=timings, counts=counts, message=message,
        hint=NO_SHOT_HINT,
    )  # fmt: skip


def plan(
    balls,
    group: str = "open",
    params: Params | None = None,
    game=None,
    *,
    rules_name: str = "eight_ball",
    paths: bool = True,
) -> Plan:
    """Plan the robot's next shot.

    balls: ``(16, 2)`` centres in m, NaN rows for balls not on the table. group: the robot's
    group, ``"open"``, ``"solids"`` or ``"stripes"``; a ``game`` (``physics.game.GameRecord``)
    given instead supplies the group and the rules. ``paths=False`` skips the drawing paths.
    """
    t_start = time.perf_counter()
    params = params or Params()
    if game is not None:
        group, rules_name = game.group, game.rules
    game_rules = rules.get(rules_name)
    if group not in game_rules.GROUPS:
        raise BadInput(
            f"unknown group {group!r}", hint=f"use one of {', '.join(game_rules.GROUPS)}"
        )
    balls = table_state.validate(balls, params)
    present = ~np.isnan(balls[:, 0])
    legal = game_rules.targets(present, group)
    on_eight = bool(game_rules.on_final(present, group))
    timings: dict[str, float] = {}
    counts: dict[str, int] = {}
    if not legal:
        return _no_shot(balls, group, on_eight, "no ball to play on the table", timings, counts)
    cfg, noise = params.planner, params.noise
    speeds_of = np.asarray(params.powers.speeds, float)

    # --- stage 1: the sweep ---------------------------------------------------------------
    t0 = time.perf_counter()
    n_grid = max(1, int(round(360.0 / cfg.angle_step_deg)))
    step = 2 * math.pi / n_grid
    grid = np.arange(n_grid) * step
    ghosts = _ghost_angles(balls, legal, params)
    base = np.concatenate([grid, ghosts])
    grid_index = np.concatenate([np.arange(n_grid), np.round(ghosts / step).astype(int) % n_grid])
    is_grid = np.arange(len(base)) < n_grid
    ok = robot.feasible(balls, base, params)
    n_power = len(speeds_of)
    angles = np.tile(base[ok], n_power)
    powers = np.repeat(np.arange(1, n_power + 1), ok.sum())
    gidx = np.tile(grid_index[ok], n_power)
    grid_cand = np.tile(is_grid[ok], n_power)
    n = len(angles)
    counts.update(candidates=n, infeasible=int((~ok).sum()) * n_power)
    if n == 0:
        timings["sweep"] = time.perf_counter() - t0
        return _no_shot(
            balls, group, on_eight, "the robot can take no shot: the striker does not fit "
            "behind the cue ball at any angle", timings, counts,
        )  # fmt: skip
    sweep = _simulate(balls, angles, speeds_of[powers - 1], params)
    verdict = game_rules.judge(sweep, present, group, params)
    timings["sweep"] = time.perf_counter() - t0

    legal_shot = ~verdict.foul
    if not legal_shot.any():
        return _no_shot(
            balls, group, on_eight, "no legal shot: every shot the robot can take is a foul "
            f"(legal first balls: {sorted(legal)})", timings, counts,
        )  # fmt: skip

    # --- choose candidates for the robustness stage ------------------------------------------
    t0 = time.perf_counter()
    worst = min(cfg.weight_foul + cfg.weight_scratch, cfg.weight_loss)
    table = np.full((n_power, n_grid), worst)
    g = grid_cand
    table[powers[g] - 1, gidx[g]] = verdict.score[g]
    smooth = _circular_smooth(table, math.radians(noise.angle_deg) / step)
    prior = 0.5 * verdict.score + 0.5 * smooth[powers - 1, gidx]
    prior = np.where(legal_shot, prior, -np.inf)
    chosen = _pick_separated(prior, angles, powers, cfg.robust_top, cfg.robust_separation_deg)
    quiet = legal_shot & ~verdict.success  # shots that, as aimed, pot nothing: safeties
    quiet[chosen] = False
    if cfg.robust_safeties and quiet.any():
        leave = np.zeros(n)  # the table each safety leaves, in score units
        if cfg.practice:  # the table comes back: a position shot, valued by the next pot
            chance = _own_chance(sweep.final[quiet], sweep.pocket[quiet], verdict.foul[quiet],
                                 game_rules, group, params)  # fmt: skip
            leave[quiet] = cfg.weight_position * chance
        else:
            chance = _opponent_chance(sweep.final[quiet], game_rules, group, params)
            leave[quiet] = -cfg.weight_opponent_table * chance
        safety_prior = np.where(quiet, prior + leave, -np.inf)
        safeties = _pick_separated(safety_prior, angles, powers, cfg.robust_safeties,
                                   cfg.robust_separation_deg)  # fmt: skip
        chosen = np.concatenate([chosen, safeties])
    K, S = len(chosen), cfg.robust_samples

    rng = np.random.default_rng(cfg.seed)
    n_tables = ROBUST_TABLES if noise.position > 0 or noise.model_rel > 0 else 1
    ev = _evaluate(balls, present, group, game_rules, angles[chosen], powers[chosen], S,
                   n_tables, params, rng)  # fmt: skip
    counts.update(robust_candidates=len(chosen), samples=K * S, robust_tables=n_tables)
    timings["robust"] = time.perf_counter() - t0 - ev.position_seconds
    timings["position"] = ev.position_seconds

    # --- confirmation: fresh samples for the finalists -----------------------------------------
    # The best of many noisy estimates is optimistic (the winner's curse): the finalists' odds
    # are measured again on fresh noise and tables, and only those fresh figures decide.
    t0 = time.perf_counter()
    intents = [_intent(verdict.success[i], p) for i, p in zip(chosen, ev.p_success, strict=True)]
    order = _rank(ev, intents, cfg.min_pot_chance)
    finalists = list(order[: cfg.confirm_top])
    safeties = [j for j in order if intents[j] == "safety"]
    if safeties and safeties[0] not in finalists:
        finalists.append(safeties[0])  # a safety to fall back on when the pots fade
    finalists = np.array(finalists, int)
    if cfg.confirm_samples and len(finalists):
        fresh = _evaluate(balls, present, group, game_rules, angles[chosen[finalists]],
                          powers[chosen[finalists]], cfg.confirm_samples, n_tables, params,
                          np.random.default_rng([cfg.seed, 1]))  # fmt: skip
        for name in ("expected", "p_success", "p_position", "p_handed", "p_foul"):
            getattr(ev, name)[finalists] = getattr(fresh, name)
        for j in finalists:
            intents[j] = _intent(verdict.success[chosen[j]], ev.p_success[j])
        counts.update(confirmed=len(finalists),
                      confirm_samples=len(finalists) * cfg.confirm_samples)  # fmt: skip
        final_order = finalists[_rank(ev, intents, cfg.min_pot_chance, finalists)]
        confirmed = set(finalists.tolist())
        rest = np.array([j for j in order if j not in confirmed], int)
        order = np.concatenate([final_order, rest])
    timings["confirm"] = time.perf_counter() - t0
    expected, p_success, p_handed = ev.expected, ev.p_success, ev.p_handed

    def entry(j: int) -> dict:
        i = int(chosen[j])
        return {
            "shot": robot.shot(balls[0], angles[i], int(powers[i]), params).to_json(),
            "score": float(expected[j]),
            "success_probability": float(p_success[j]),
            "position_value": float(ev.p_position[j]),
            "opponent_value": float(p_handed[j]),
            "intent": intents[j],
            "predicted": _predicted(sweep, i),
        }

    best = int(order[0])
    i_best = int(chosen[best])
    the_shot = robot.shot(balls[0], angles[i_best], int(powers[i_best]), params)
    predicted = _predicted(sweep, i_best)
    intent = intents[best]
    drawn = None
    if paths:
        t0 = time.perf_counter()
        traced = _simulate(
            balls, np.array([the_shot.angle]), speeds_of[[the_shot.power - 1]], params, paths=True
        )
        drawn = _paths_json(traced, balls)
        timings["paths"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    return Plan(
        shot=the_shot,
        score=float(expected[best]),
        success_probability=float(p_success[best]),
        predicted=predicted,
        balls=balls,
        group=group,
        on_eight=on_eight,
        paths=drawn,
        alternatives=[entry(int(j)) for j in order[1 : 1 + cfg.alternatives]],
        timings=timings,
        counts=counts,
        intent=intent,
        opponent_value=float(p_handed[best]),
        position_value=float(ev.p_position[best]),
        message=_describe(predicted, float(p_success[best]), intent, float(p_handed[best]),
                          float(ev.p_position[best]) if cfg.practice else None),
    )


def _pick_separated(prior, angles, powers, k: int, separation_deg: float) -> np.ndarray:
    """Up to k indices of the best ``prior`` (finite only), no two of one power closer than
    ``separation_deg``."""
    sep = math.radians(separation_deg)
    picked: list[int] = []
    for i in np.argsort(-prior, kind="stable"):
        if not np.isfinite(prior[i]) or len(picked) == k:
            break
        close = False
        for j in picked:
            if powers[j] == powers[i]:
                d = abs((angles[i] - angles[j] + math.pi) % (2 * math.pi) - math.pi)
                if d < sep:
                    close = True
                    break
        if not close:
            picked.append(int(i))
    return np.array(picked, int)


def _evaluate(balls, present, group, game_rules, angles, powers, samples: int, n_tables: int,
              params: Params, rng) -> SimpleNamespace:
    """Each candidate (``angles, powers (K,)``) simulated ``samples`` times under the execution
    noise, over ``n_tables`` table states drawn around ``balls``; per candidate (``(K,)``):
    ``expected`` score with position play, ``p_success``, ``p_position`` (the robot's next-shot
    chance where the visit goes on) and ``p_handed`` (the opponent's where it ends)."""
    cfg, noise = params.planner, params.noise
    K, S = len(angles), samples
    speeds_of = np.asarray(params.powers.speeds, float)
    noisy_angles = angles[:, None] + math.radians(noise.angle_deg) * rng.standard_normal((K, S))
    noisy_speeds = speeds_of[powers - 1, None] * (1 + noise.speed_rel * rng.standard_normal((K, S)))
    noisy_speeds = np.maximum(noisy_speeds, 0.0)
    tables = [perturbed(balls, noise.position, rng, params) for _ in range(n_tables)]
    models = [model_variant(params, noise.model_rel, rng) for _ in tables]
    robust = _simulate_tables(tables, np.mod(noisy_angles, 2 * math.pi), noisy_speeds, models)
    rv = game_rules.judge(robust, present, group, params)
    t0 = time.perf_counter()
    goes_on = rv.success & ~rv.win
    turn_over = ~rv.success & ~rv.win & ~rv.loss
    if cfg.practice:  # the table comes back after a miss: only a foul hands anything over
        goes_on |= turn_over & ~rv.foul
        turn_over &= rv.foul
    value = np.zeros(K * S)
    if cfg.weight_position and goes_on.any():
        value[goes_on] = _own_chance(robust.final[goes_on], robust.pocket[goes_on],
                                     rv.foul[goes_on], game_rules, group, params)  # fmt: skip
    handed = np.zeros(K * S)  # the opponent's chance where the robot's visit ends
    if cfg.weight_opponent_table and turn_over.any():
        handed[turn_over & rv.foul] = 1.0  # ball in hand
        leave = turn_over & ~rv.foul
        if leave.any():
            handed[leave] = _opponent_chance(robust.final[leave], game_rules, group, params)
    total = rv.score + cfg.weight_position * value - cfg.weight_opponent_table * handed
    return SimpleNamespace(
        expected=total.reshape(K, S).mean(axis=1),
        p_success=rv.success.reshape(K, S).mean(axis=1),
        p_position=value.reshape(K, S).mean(axis=1),
        p_handed=handed.reshape(K, S).mean(axis=1),
        p_foul=rv.foul.reshape(K, S).mean(axis=1),
        position_seconds=time.perf_counter() - t0,
    )


def _rank(ev, intents, min_pot_chance: float, among=None) -> np.ndarray:
    """Order of the candidates ``among`` (default all; positions into it): the best expected
    score first (ties: the higher success probability), pot attempts below ``min_pot_chance``
    after every other shot when one of those fouls at most ``SAFE_FOUL`` of the time."""
    idx = np.arange(len(intents)) if among is None else np.asarray(among)
    expected, p_success = ev.expected[idx], ev.p_success[idx]
    risky = np.array([intents[j] == "pot" for j in idx]) & (p_success < min_pot_chance)
    sound = ~risky & (ev.p_foul[idx] <= SAFE_FOUL)
    ranked = np.where(risky, -np.inf, expected) if sound.any() else expected
    return np.lexsort((-p_success, -expected, -ranked))


def _intent(pots_as_aimed: bool, p_success: float) -> str:
    """``"pot"`` for a pot attempt, ``"safety"`` for a shot that pots nothing as aimed and
    under noise pots less than ``SAFETY_MAX_CHANCE`` of the time (a shot on a pot's edge, that
    pots more often, is counted as an attempt)."""
    return "pot" if pots_as_aimed or p_success >= SAFETY_MAX_CHANCE else "safety"


def _own_chance(final, pocket, foul, game_rules, group: str, params: Params) -> np.ndarray:
    """The robot's best next-pot chance (cheap estimate) on each table ``final (M, 16, 2)``
    after shots that pocketed ``pocket (M, 16)``."""
    nxt = game_rules.next_targets(final, pocket, foul, group)
    return position.position_value(final, nxt, params)


def _opponent_chance(final: np.ndarray, game_rules, group: str, params: Params) -> np.ndarray:
    """The opponent's best next-pot chance (cheap estimate) on each table ``final (M, 16, 2)``
    the robot hands over after a legal shot (a foul is ball in hand, counted by the caller)."""
    return position.position_value(final, game_rules.opponent_targets(final, group), params)


def _describe(predicted: dict, p: float, intent: str = "pot", handed: float = 0.0,
              practice_next: float | None = None) -> str:
    pots = ", ".join(f"{b} in pocket {k}" for b, k in predicted["pocketed"]) or "nothing"
    fc = predicted["first_contact"]
    first = f"hit {fc if fc is not None else 'no ball'} first"
    if intent == "safety" and practice_next is not None:
        return f"position shot: {first}, pot {pots}, next pot {practice_next:.0%} (practice)"
    if intent == "safety":
        return f"safety: {first}, pot {pots}, leave the opponent {handed:.0%} (no pot worth trying)"
    return f"{first}, pot {pots} (success {p:.0%})"
