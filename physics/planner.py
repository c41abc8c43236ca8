"""The shot planner (the seed's InferenceEngine): table state + group → the shot to take, and why.

``plan(balls, group, params, game)`` is a pipeline of stages, each a function whose result is a
frozen dataclass, each batched through the simulator:

1. :func:`candidates` → :class:`Candidates`. Every cue-ball direction at
   ``planner.angle_step_deg`` (default 0.25°, 1440 angles) plus the ghost-ball direction of
   every (legal ball, pocket), plain and corrected for the model's throw at each power's speed
   (``physics.throw``: with ball–ball friction the plain ghost misses by up to a few tenths of
   a degree, more than the grid's step), each at the three powers. Shots the robot cannot take
   (``physics.robot``) are dropped before simulating (the simulator takes any batch size
   without recompiling, so the batch is not padded).
2. :func:`sweep` → :class:`Sweep`. Each candidate simulated once as aimed and judged by the
   game's rules (``physics.rules``) into a score; the scores of the grid angles per power are
   the plan's ``sweep`` (the dashboard's score-over-angle chart).
3. :func:`robust` → :class:`Ranked`. The ``robust_top`` best legal candidates (ranked by their
   score blended with the score of their angular neighbourhood, at least
   ``robust_separation_deg`` apart) and the ``robust_safeties`` best *safeties* (legal shots
   that pot nothing as aimed, ranked by the table they leave the opponent) are re-simulated
   ``robust_samples`` times each (:func:`estimate`) under the execution noise
   (``physics.noise``: aim σ_a, speed σ_v), spread over ``ROBUST_TABLES`` table states drawn
   around the observed one (σ_p per ball, each with its model variant when
   ``noise.model_rel``), one simulator call each, so an object ball, a blocker or a kissed ball
   a millimetre off is part of the estimate.
4. :func:`position_play` → :class:`Position`, inside every estimate. Every noisy sample that
   pots and keeps the visit going adds ``weight_position ×`` the cheap next-shot chance from
   where its cue ball stopped (``physics.position``); every sample that ends the visit
   subtracts ``weight_opponent_table ×`` the opponent's chance from where the balls stopped (1
   after a foul: ball in hand).
5. :func:`confirm` → :class:`Ranked`. The best of many noisy estimates is optimistic (the
   winner's curse): the ``confirm_top`` finalists, and the best safety, are simulated again on
   ``confirm_samples`` fresh samples and table states, and only those fresh figures rank them.
6. :func:`choice` → :class:`Choice`. The shot with the best expected score wins (ties: the
   higher success probability), except that a pot attempt below ``min_pot_chance`` gives way
   to the best safety where one fouls at most ``SAFE_FOUL`` of the time and leaves the
   opponent at most ``safety_max_leave``; the runners-up are reported as alternatives.

Then the chosen shot is simulated once more with paths, for drawing.

Ball in hand (``plan(..., ball_in_hand=True)``) first runs :func:`ball_in_hand_stage` →
:class:`Placement`: every free cue-ball placement (behind the head string when the rules say
so) ranked by its best straight pot in one cheap batch, the best few simulated under noise with
their best pots; the stages above then plan from the chosen spot, which the plan carries as
``place``. A plan on the eight names its ``called_pocket``.

Decisions: a table with no legal shot (every shot the robot can take fouls, or no ball to play)
gives a :class:`Plan` whose ``shot`` is None, with a ``message`` and a ``hint`` — not an error,
as the input was valid (seed §8.2.2: the PC then does not answer the µC). A plan's ``intent``
is ``"pot"`` or ``"safety"`` (a shot that pots nothing as aimed and pots under noise less than
``SAFETY_MAX_CHANCE`` of the time); with no pot worth its risk, the safety is proposed. With
``planner.practice`` the robot plays alone: a shot that ends the visit without a foul is valued
by the robot's own next pot (a position shot), not by the opponent's. Noise samples are
seeded by ``planner.seed``, so a plan is repeatable. The rules are the game record's, else
``planner.game``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from physics import noise, position, robot, rules, table_state, throw
from physics.errors import BadInput
from physics.params import Params
from physics.rules import Rules, Verdict

SAFETY_MAX_CHANCE = 0.2  # a shot that pots nothing as aimed is a safety if it pots less often
SAFE_FOUL = 0.1  # a safety that fouls more often than this does not displace a long-odds pot
ROBUST_TABLES = 8  # table states sampled around the observed one for the robustness stage
# (4 missed shots that hang on where one ball sits; 16 cost 0.4 s more per plan, past the
# 1 s budget of `bench plan`)
SWEEP_DECIMALS = 3  # a plan's sweep chart keeps its scores to this many decimals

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
    sweep: dict | None = None  # the sweep's score over angle per power (Sweep.to_json)
    place: list[float] | None = None  # ball in hand: where to put the cue ball, [x, y] m
    placement: dict | None = None  # ball in hand: the placement search (Placement.to_json)

    @property
    def called_pocket(self) -> int | None:
        """The pocket the shot calls for the final ball (the eight), when it pots it."""
        if not self.predicted or not self.on_eight:
            return None
        final_ball = rules.get(rules.DEFAULT).FINAL_BALL
        return next((int(k) for b, k in self.predicted["pocketed"] if b == final_ball), None)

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
            "sweep": self.sweep,
            "place": self.place,
            "placement": self.placement,
            "called_pocket": self.called_pocket,
        }


def _simulate(balls, angles, speeds, params, paths=False, table_of=None):
    from physics import simulate

    return simulate(balls, angles, speeds, params, paths=paths, table_of=table_of)


@dataclass(frozen=True)
class Outcomes:
    """The outcome fields the rules and position play read of M simulated shots."""

    final: np.ndarray  # (M, 16, 2) where the balls stopped, m; NaN rows: pocketed or absent
    pocket: np.ndarray  # (M, 16) pocket index of each ball, -1 for none
    first_contact: np.ndarray  # (M,) the ball the cue ball touched first, -1 for none
    cushion_after_contact: np.ndarray  # (M,) bool


def _simulate_tables(tables, angles: np.ndarray, speeds: np.ndarray,
                     models: list[Params]) -> Outcomes:  # fmt: skip
    """Simulate ``(K, S)`` noisy shots, sample ``s`` on ``tables[s % len(tables)]`` with the
    physics of ``models[s % len(tables)]``; outcomes flat ``(K·S, …)`` in sample order. The
    tables that share a model are one simulator batch (all of them unless ``noise.model_rel``
    draws a model per table)."""
    from physics.simulator import TABLES

    K, S = angles.shape
    n = len(tables)
    which = np.tile(np.arange(S) % n, K)  # the table of each flat sample
    out: dict[str, np.ndarray] = {}
    groups: dict[int, list[int]] = {}
    for t, model in enumerate(models):
        same = next((g for g in groups if models[g] == model), t)
        groups.setdefault(same, []).append(t)
    for first, members in groups.items():
        for c in range(0, len(members), TABLES):
            chunk = members[c : c + TABLES]
            idx = np.flatnonzero(np.isin(which, chunk))
            if len(idx) == 0:
                continue
            local = np.searchsorted(chunk, which[idx])  # members are ascending
            sim = _simulate(np.stack([tables[t] for t in chunk]), angles.ravel()[idx],
                            speeds.ravel()[idx], models[first], table_of=local)  # fmt: skip
            for name in Outcomes.__dataclass_fields__:
                v = np.asarray(getattr(sim, name))
                if name not in out:
                    out[name] = np.zeros((K * S, *v.shape[1:]), v.dtype)
                out[name][idx] = v
    return Outcomes(**out)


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


def _ghost_pairs(balls: np.ndarray, legal: frozenset[int],
                 params: Params) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Object-ball centres and aim points ``(G, 2)`` of every (legal ball, existing pocket)
    whose plain ghost-ball cut is below 90°."""
    ids = sorted(legal)
    if not ids:
        return np.zeros((0, 2)), np.zeros((0, 2))
    aims, _, _, present = position.pocket_aims(params)
    R = params.ball.radius
    obj = balls[ids][:, None, :]  # (B, 1, 2)
    u = aims[None] - obj
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    a = obj - 2 * R * u - balls[0]
    cos_cut = (a * u).sum(-1) / np.maximum(np.linalg.norm(a, axis=-1), 1e-12)
    ok = present[None] & (cos_cut > 0)
    return np.broadcast_to(obj, u.shape)[ok], np.broadcast_to(aims[None], u.shape)[ok]


def _ghost_angles(balls: np.ndarray, legal: frozenset[int], params: Params) -> np.ndarray:
    """Cue-ball directions to the plain ghost ball of every (legal ball, existing pocket) whose
    cut is below 90° (frictionless geometry)."""
    obj, aims = _ghost_pairs(balls, legal, params)
    u = aims - obj
    u /= np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    a = obj - 2 * params.ball.radius * u - balls[0]
    return np.mod(np.arctan2(a[:, 1], a[:, 0]), 2 * math.pi)


def _thrown_ghost_angles(balls: np.ndarray, legal: frozenset[int], params: Params) -> np.ndarray:
    """``(powers, G)`` the same directions corrected for the model's throw at each power's
    speed (:func:`physics.throw.corrected_ghost_angles`); NaN where there is none."""
    obj, aims = _ghost_pairs(balls, legal, params)
    speeds = np.asarray(params.powers.speeds, float)
    return throw.corrected_ghost_angles(balls[0], obj, aims, speeds, params)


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


# --- the stages ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Situation:
    """What every stage knows of the table: the state, the rules and the robot's group."""

    balls: np.ndarray  # (16, 2) centres, m; NaN rows for balls not on the table
    present: np.ndarray  # (16,) bool
    group: str
    rules: Rules
    legal: frozenset[int]  # balls the cue ball may touch first


@dataclass(frozen=True)
class Candidates:
    """Stage 1: the shots the sweep simulates (the robot can take each), ``(N,)`` each."""

    angles: np.ndarray  # rad
    powers: np.ndarray  # int, 1 to 3
    grid_index: np.ndarray  # int: the nearest angle of the sweep's grid
    on_grid: np.ndarray  # bool: a grid angle (else the exact direction to a ghost ball)
    n_grid: int  # angles on the grid, 2π / step
    step: float  # rad between grid angles
    infeasible: int  # shots dropped because the striker does not fit


def candidates(table: Situation, params: Params) -> Candidates:
    """Every grid direction at ``planner.angle_step_deg`` plus the ghost-ball direction of every
    (legal ball, pocket), plain and corrected for the model's throw at each power's speed
    (:mod:`physics.throw`), each at every power; shots the robot cannot take dropped."""
    n_grid = max(1, int(round(360.0 / params.planner.angle_step_deg)))
    step = 2 * math.pi / n_grid
    grid = np.arange(n_grid) * step
    ghosts = _ghost_angles(table.balls, table.legal, params)
    thrown = _thrown_ghost_angles(table.balls, table.legal, params)
    angles, powers, on_grid = [], [], []
    for p in range(len(params.powers.speeds)):
        extra = thrown[p][np.isfinite(thrown[p])]
        base = np.concatenate([grid, ghosts, extra])
        angles.append(base)
        powers.append(np.full(len(base), p + 1))
        on_grid.append(np.arange(len(base)) < n_grid)
    angles, powers, on_grid = (np.concatenate(x) for x in (angles, powers, on_grid))
    ok = robot.feasible(table.balls, angles, params)
    grid_index = np.round(angles / step).astype(int) % n_grid
    return Candidates(
        angles=angles[ok], powers=powers[ok], grid_index=grid_index[ok], on_grid=on_grid[ok],
        n_grid=n_grid, step=step, infeasible=int((~ok).sum()),
    )  # fmt: skip


@dataclass(frozen=True)
class Sweep:
    """Stage 2: every candidate simulated once as aimed and judged by the rules."""

    candidates: Candidates
    outcome: object  # the simulator's output for the candidates, (N, …) fields
    verdict: Verdict
    by_angle: np.ndarray  # (powers, n_grid) score of each grid shot; NaN where not simulated

    def to_json(self) -> dict:
        """The chart of score over angle: ``{"angle_step_deg", "scores": [[score or null ×
        n_grid] per power]}``, grid angle ``i`` at ``i × angle_step_deg``."""
        rounded = np.round(self.by_angle, SWEEP_DECIMALS)
        return {
            "angle_step_deg": math.degrees(self.candidates.step),
            "scores": [[None if v != v else v for v in row] for row in rounded.tolist()],  # NaN
        }


def sweep(table: Situation, cands: Candidates, params: Params) -> Sweep:
    """Simulate and judge every candidate; the scores of the grid shots by power and angle."""
    speeds_of = np.asarray(params.powers.speeds, float)
    outcome = _simulate(table.balls, cands.angles, speeds_of[cands.powers - 1], params)
    verdict = table.rules.judge(outcome, table.present, table.group, params)
    by_angle = np.full((len(speeds_of), cands.n_grid), np.nan)
    g = cands.on_grid
    by_angle[cands.powers[g] - 1, cands.grid_index[g]] = verdict.score[g]
    return Sweep(cands, outcome, verdict, by_angle)


@dataclass(frozen=True)
class Position:
    """Stage 4 (run inside robust and confirm): what each noisy sample leaves, ``(M,)`` each."""

    own: np.ndarray  # the robot's next-pot chance where its visit goes on, else 0
    handed: np.ndarray  # the opponent's next-pot chance where the visit ends (1: ball in hand)
    seconds: float


def position_play(table: Situation, outcome: Outcomes, verdict: Verdict,
                  params: Params) -> Position:  # fmt: skip
    """Position play: every sample that pots and keeps the visit going is worth the robot's
    cheap next-shot chance from where its cue ball stopped (``physics.position``); every sample
    that ends the visit hands the opponent their chance from where the balls stopped (1 after a
    foul: ball in hand). In practice a miss without a foul keeps the visit going."""
    t0 = time.perf_counter()
    cfg, rv = params.planner, verdict
    goes_on = rv.success & ~rv.win
    turn_over = ~rv.success & ~rv.win & ~rv.loss
    if cfg.practice:  # the table comes back after a miss: only a foul hands anything over
        goes_on |= turn_over & ~rv.foul
        turn_over &= rv.foul
    own = np.zeros(len(rv.score))
    if cfg.weight_position and goes_on.any():
        own[goes_on] = _own_chance(outcome.final[goes_on], outcome.pocket[goes_on],
                                   rv.foul[goes_on], table, params)  # fmt: skip
    handed = np.zeros(len(rv.score))
    if cfg.weight_opponent_table and turn_over.any():
        handed[turn_over & rv.foul] = 1.0  # ball in hand
        leave = turn_over & ~rv.foul
        if leave.any():
            handed[leave] = _opponent_chance(outcome.final[leave], table, params)
    return Position(own, handed, time.perf_counter() - t0)


@dataclass(frozen=True)
class Estimate:
    """Candidates' figures over their noisy samples, ``(K,)`` each."""

    expected: np.ndarray  # mean score with position play
    p_success: np.ndarray  # share of samples that succeed
    p_position: np.ndarray  # mean robot's next-shot chance where the visit goes on
    p_handed: np.ndarray  # mean opponent's chance where it ends
    p_foul: np.ndarray  # share of samples that foul
    position_seconds: float

    def replaced(self, at: np.ndarray, fresh: Estimate) -> Estimate:
        """These figures with those of candidates ``at`` replaced by ``fresh``'s."""
        merged = {}
        for name in ("expected", "p_success", "p_position", "p_handed", "p_foul"):
            v = getattr(self, name).copy()
            v[at] = getattr(fresh, name)
            merged[name] = v
        return Estimate(**merged, position_seconds=self.position_seconds)


def estimate(table: Situation, angles: np.ndarray, powers: np.ndarray, samples: int, n_tables: int,
             params: Params, rng: np.random.Generator) -> Estimate:  # fmt: skip
    """Each candidate (``angles, powers (K,)``) simulated ``samples`` times under the execution
    noise (:func:`physics.noise.executed`) over ``n_tables`` table states drawn around the
    observed one (:func:`physics.noise.perturbed`), each with its model variant
    (:func:`physics.noise.model_variant`), judged and valued with position play."""
    cfg, sigma = params.planner, params.noise
    K, S = len(angles), samples
    speeds_of = np.asarray(params.powers.speeds, float)
    aims, speeds = noise.executed(angles, speeds_of[powers - 1], sigma, rng, samples=S)
    tables = [noise.perturbed(table.balls, sigma.position, rng, params) for _ in range(n_tables)]
    models = [noise.model_variant(params, sigma.model_rel, rng) for _ in tables]
    outcome = _simulate_tables(tables, aims, speeds, models)
    rv = table.rules.judge(outcome, table.present, table.group, params)
    pos = position_play(table, outcome, rv, params)
    total = rv.score + cfg.weight_position * pos.own - cfg.weight_opponent_table * pos.handed

    def mean(v):
        return v.reshape(K, S).mean(axis=1)

    return Estimate(expected=mean(total), p_success=mean(rv.success), p_position=mean(pos.own),
                    p_handed=mean(pos.handed), p_foul=mean(rv.foul),
                    position_seconds=pos.seconds)  # fmt: skip


@dataclass(frozen=True)
class Ranked:
    """Stages 3 and 5: candidates re-simulated under noise, ranked."""

    chosen: np.ndarray  # (K,) indices into the sweep's candidates
    estimate: Estimate
    intents: tuple[str, ...]  # (K,) "pot" or "safety"
    order: np.ndarray  # (K,) positions into ``chosen``, best first
    n_tables: int  # table states drawn per estimate
    confirmed: int = 0  # finalists measured again on fresh samples


def robust(table: Situation, sw: Sweep, params: Params) -> Ranked:
    """The ``robust_top`` best legal candidates (their score blended with their angular
    neighbourhood's, ``robust_separation_deg`` apart) and the ``robust_safeties`` best
    safeties (ranked by the table they leave), each re-simulated ``robust_samples`` times."""
    cfg, c, v = params.planner, sw.candidates, sw.verdict
    worst = min(cfg.weight_foul + cfg.weight_scratch, cfg.weight_loss)
    by_angle = np.where(np.isnan(sw.by_angle), worst, sw.by_angle)
    smooth = _circular_smooth(by_angle, math.radians(params.noise.angle_deg) / c.step)
    prior = 0.5 * v.score + 0.5 * smooth[c.powers - 1, c.grid_index]
    legal_shot = ~v.foul
    prior = np.where(legal_shot, prior, -np.inf)
    chosen = _pick_separated(prior, c.angles, c.powers, cfg.robust_top, cfg.robust_separation_deg)
    quiet = legal_shot & ~v.success  # shots that, as aimed, pot nothing: safeties
    quiet[chosen] = False
    if cfg.robust_safeties and quiet.any():
        final = sw.outcome.final
        leave = np.zeros(len(prior))  # the table each safety leaves, in score units
        if cfg.practice:  # the table comes back: a position shot, valued by the next pot
            chance = _own_chance(final[quiet], sw.outcome.pocket[quiet], v.foul[quiet], table,
                                 params)  # fmt: skip
            leave[quiet] = cfg.weight_position * chance
        else:
            leave[quiet] = -cfg.weight_opponent_table * _opponent_chance(final[quiet], table,
                                                                         params)  # fmt: skip
        safety_prior = np.where(quiet, prior + leave, -np.inf)
        safeties = _pick_separated(safety_prior, c.angles, c.powers, cfg.robust_safeties,
                                   cfg.robust_separation_deg)  # fmt: skip
        chosen = np.concatenate([chosen, safeties])
    noisy = params.noise.position > 0 or params.noise.model_rel > 0
    n_tables = ROBUST_TABLES if noisy else 1
    ev = estimate(table, c.angles[chosen], c.powers[chosen], cfg.robust_samples, n_tables,
                  params, np.random.default_rng(cfg.seed))  # fmt: skip
    intents = tuple(_intent(v.success[i], p) for i, p in zip(chosen, ev.p_success, strict=True))
    return Ranked(chosen, ev, intents, _rank(ev, intents, cfg), n_tables)


def confirm(table: Situation, sw: Sweep, rb: Ranked, params: Params) -> Ranked:
    """The best of many noisy estimates is optimistic (the winner's curse): the ``confirm_top``
    finalists, and the best safety, are simulated again on ``confirm_samples`` fresh samples
    and table states, and only those fresh figures rank them (ahead of the rest)."""
    cfg = params.planner
    finalists = list(rb.order[: cfg.confirm_top])
    safeties = [j for j in rb.order if rb.intents[j] == "safety"]
    if safeties and safeties[0] not in finalists:
        finalists.append(safeties[0])  # a safety to fall back on when the pots fade
    finalists = np.array(finalists, int)
    if not cfg.confirm_samples or not len(finalists):
        return rb
    at = rb.chosen[finalists]
    fresh = estimate(table, sw.candidates.angles[at], sw.candidates.powers[at],
                     cfg.confirm_samples, rb.n_tables, params,
                     np.random.default_rng([cfg.seed, 1]))  # fmt: skip
    ev = rb.estimate.replaced(finalists, fresh)
    intents = list(rb.intents)
    for j in finalists:
        intents[j] = _intent(sw.verdict.success[rb.chosen[j]], ev.p_success[j])
    final_order = finalists[_rank(ev, intents, cfg, finalists)]
    done = set(finalists.tolist())
    rest = np.array([j for j in rb.order if j not in done], int)
    return replace(rb, estimate=ev, intents=tuple(intents),
                   order=np.concatenate([final_order, rest]), confirmed=len(finalists))


@dataclass(frozen=True)
class Choice:
    """Stage 6: the shot to take, why, and the runners-up."""

    shot: robot.Shot
    score: float
    success_probability: float
    predicted: dict
    intent: str
    position_value: float
    opponent_value: float
    alternatives: list[dict]
    message: str


def choice(table: Situation, sw: Sweep, ranked: Ranked, params: Params) -> Choice:
    """The best-ranked candidate, with the next ``planner.alternatives`` as alternatives."""
    c, ev = sw.candidates, ranked.estimate

    def entry(j: int) -> dict:
        i = int(ranked.chosen[j])
        return {
            "shot": robot.shot(table.balls[0], c.angles[i], int(c.powers[i]), params).to_json(),
            "score": float(ev.expected[j]),
            "success_probability": float(ev.p_success[j]),
            "position_value": float(ev.p_position[j]),
            "opponent_value": float(ev.p_handed[j]),
            "intent": ranked.intents[j],
            "predicted": _predicted(sw.outcome, i),
        }

    best = entry(int(ranked.order[0]))
    j = int(ranked.order[0])
    i = int(ranked.chosen[j])
    practice_next = best["position_value"] if params.planner.practice else None
    return Choice(
        shot=robot.shot(table.balls[0], c.angles[i], int(c.powers[i]), params),
        score=best["score"],
        success_probability=best["success_probability"],
        predicted=best["predicted"],
        intent=best["intent"],
        position_value=best["position_value"],
        opponent_value=best["opponent_value"],
        alternatives=[entry(int(k)) for k in ranked.order[1 : 1 + params.planner.alternatives]],
        message=_describe(best["predicted"], best["success_probability"], best["intent"],
                          best["opponent_value"], practice_next),
    )  # fmt: skip


@dataclass(frozen=True)
class Placement:
    """Ball in hand: where the cue ball goes, found by a search over free placements."""

    spot: np.ndarray  # (2,) the chosen cue-ball centre, m
    kitchen: bool  # the search kept behind the head string
    considered: int  # free placements ranked by the cheap estimate
    simulated: int  # placements whose best shots were simulated under noise
    expected: float  # the best shot's expected score from the spot (Estimate.expected)
    p_success: float  # ... and its success rate under noise
    seconds: float

    def to_json(self) -> dict:
        return {"spot": np.round(self.spot, 5).tolist(), "kitchen": self.kitchen,
                "considered": self.considered, "simulated": self.simulated,
                "expected": self.expected, "p_success": self.p_success,
                "seconds": self.seconds}  # fmt: skip


PLACE_STEP = 0.04  # m between the placements of the search's grid
PLACE_CLEARANCE = 0.002  # m: a placement is this far from every ball
PLACE_TOP = 8  # placements (best by the cheap estimate) whose shots are simulated
PLACE_SHOTS = 3  # best straight pots per placement simulated, each at powers 1 and 2
PLACE_SAMPLES = 10  # noisy samples per shot (3 shots × 2 powers × 10: the small queue)


def placements(balls: np.ndarray, params: Params, kitchen: bool = False) -> np.ndarray:
    """``(P, 2)`` cue-ball centres on a ``PLACE_STEP`` grid where the cue ball fits: inside
    the cushions, out of the pocket mouths, ``PLACE_CLEARANCE`` from every object ball; behind
    the head string (``x ≤ L/4``) when ``kitchen``."""
    from physics import geometry

    R, L, W = params.ball.radius, params.table.length, params.table.width
    margin = R + PLACE_CLEARANCE
    far_x = L / 4 if kitchen else L - margin
    xs = np.arange(margin, far_x + 1e-9, PLACE_STEP)
    ys = np.arange(margin, W - margin + 1e-9, PLACE_STEP)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    others = balls[1:][~np.isnan(balls[1:, 0])]
    if len(others):
        gap = np.linalg.norm(grid[:, None] - others[None], axis=-1).min(axis=1)
        grid = grid[gap > 2 * R + PLACE_CLEARANCE]
    g = geometry.table_geometry(params)
    return np.array([q for q in grid if g.in_pocket(q[0], q[1]) < 0]).reshape(-1, 2)


def ball_in_hand_stage(table: Situation, params: Params, kitchen: bool = False) -> Placement:
    """Ball in hand: rank every free placement (:func:`placements`) by its best straight pot
    (the cheap estimate of ``physics.position``, all placements in one batch), then simulate
    the ``PLACE_SHOTS`` best pots of each of the ``PLACE_TOP`` best placements at two powers
    under noise (:func:`estimate`, the robust stage's machinery with position play) and keep
    the placement whose best shot has the best expected score. With no straight pot anywhere
    the placement with the best cheap estimate (or the head spot's nearest free point) wins."""
    from physics import layouts

    t0 = time.perf_counter()
    spots = placements(table.balls, params, kitchen)
    if not len(spots):
        spot = layouts.cue_free_spot(table.balls, layouts.head_spot(params), params)
        return Placement(spot, kitchen, 0, 0, 0.0, 0.0, time.perf_counter() - t0)
    tables = np.repeat(table.balls[None], len(spots), axis=0)
    tables[:, 0] = spots
    mask = np.zeros((len(spots), 16), bool)
    mask[:, sorted(table.legal)] = True
    chance, angle = position.pot_chances(tables, mask, params)
    flat_chance = chance.reshape(len(spots), -1)
    order = np.argsort(-flat_chance.max(axis=1), kind="stable")[:PLACE_TOP]
    order = order[flat_chance[order].max(axis=1) > 0]
    if not len(order):  # no straight pot anywhere: the head spot's nearest free point (the
        # grid's first spot, a corner, was taken before: the striker often fits no shot there,
        # and a game of self-play passed ball in hand to and fro until it was abandoned)
        spot = layouts.cue_free_spot(table.balls, layouts.head_spot(params), params)
        return Placement(spot, kitchen, len(spots), 0, 0.0, 0.0, time.perf_counter() - t0)
    rng = np.random.default_rng([params.planner.seed, 2])
    best = (-np.inf, 0.0, order[0])
    for k in order:
        shots = np.argsort(-flat_chance[k])[:PLACE_SHOTS]
        shots = shots[flat_chance[k, shots] > 0]
        angles = np.tile(angle.reshape(len(spots), -1)[k, shots], 2)
        powers = np.repeat([1, 2], len(shots))
        here = replace(table, balls=tables[k])
        ev = estimate(here, angles, powers, PLACE_SAMPLES, 1, params, rng)
        j = int(np.argmax(ev.expected))
        if ev.expected[j] > best[0]:
            best = (float(ev.expected[j]), float(ev.p_success[j]), k)
    return Placement(spots[best[2]], kitchen, len(spots), len(order), best[0], best[1],
                     time.perf_counter() - t0)  # fmt: skip


def plan(
    balls,
    group: str = "open",
    params: Params | None = None,
    game=None,
    *,
    paths: bool = True,
    ball_in_hand: bool = False,
    kitchen: bool = False,
) -> Plan:
    """Plan the robot's next shot: candidates → sweep → robust → confirm → choice (position play
    inside robust and confirm), then the chosen shot's paths.

    balls: ``(16, 2)`` centres in m, NaN rows for balls not on the table. group: the robot's
    group (one of the game's ``GROUPS``); a ``game`` (``physics.game.GameRecord``) given instead
    supplies the group and the rules, else the rules are ``params.planner.game``.
    ``paths=False`` skips the drawing paths. With ``ball_in_hand`` (or a game, such as a
    ``physics.match.Match``, whose ``robot_in_hand`` is true) the cue ball is first placed by
    :func:`ball_in_hand_stage` (behind the head string when ``kitchen``; the cue ball's row may be
    NaN) and the plan, made from there, carries the spot as ``place``.
    """
    t_start = time.perf_counter()
    params = params or Params()
    if game is not None and getattr(game, "robot_in_hand", False):
        ball_in_hand, kitchen = True, bool(getattr(game, "kitchen", False))
    table = _table(_with_cue(balls, params) if ball_in_hand else balls, group, params, game)
    placed = None
    if ball_in_hand and table.legal:
        placed = ball_in_hand_stage(table, params, kitchen)
        moved = table.balls.copy()
        moved[0] = placed.spot
        table = replace(table, balls=moved)
    on_eight = bool(table.rules.on_final(table.present, table.group))
    timings: dict[str, float] = {}
    counts: dict[str, int] = {}

    def no_shot(message: str) -> Plan:
        return _no_shot(table.balls, table.group, on_eight, message, timings, counts)

    if not table.legal:
        return no_shot("no ball to play on the table")
    t0 = time.perf_counter()
    cands = candidates(table, params)
    counts.update(candidates=len(cands.angles), infeasible=cands.infeasible)
    if len(cands.angles) == 0:
        timings["sweep"] = time.perf_counter() - t0
        return no_shot("the robot can take no shot: the striker does not fit behind the cue "
                       "ball at any angle")  # fmt: skip
    sw = sweep(table, cands, params)
    timings["sweep"] = time.perf_counter() - t0
    if sw.verdict.foul.all():
        return no_shot("no legal shot: every shot the robot can take is a foul "
                       f"(legal first balls: {sorted(table.legal)})")  # fmt: skip

    t0 = time.perf_counter()
    rb = robust(table, sw, params)
    samples = len(rb.chosen) * params.planner.robust_samples
    counts.update(robust_candidates=len(rb.chosen), samples=samples, robust_tables=rb.n_tables)
    timings["robust"] = time.perf_counter() - t0 - rb.estimate.position_seconds
    timings["position"] = rb.estimate.position_seconds

    t0 = time.perf_counter()
    ranked = confirm(table, sw, rb, params)
    if ranked.confirmed:
        n = ranked.confirmed
        counts.update(confirmed=n, confirm_samples=n * params.planner.confirm_samples)
    timings["confirm"] = time.perf_counter() - t0

    chosen = choice(table, sw, ranked, params)
    drawn = None
    if paths:
        t0 = time.perf_counter()
        traced = _simulate(table.balls, np.array([chosen.shot.angle]),
                           np.array([params.power_speed(chosen.shot.power)]), params,
                           paths=True)  # fmt: skip
        drawn = _paths_json(traced, table.balls)
        timings["paths"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    return Plan(
        shot=chosen.shot, score=chosen.score, success_probability=chosen.success_probability,
        predicted=chosen.predicted, balls=table.balls, group=table.group, on_eight=on_eight,
        paths=drawn, alternatives=chosen.alternatives, timings=timings, counts=counts,
        intent=chosen.intent, opponent_value=chosen.opponent_value,
        position_value=chosen.position_value, message=chosen.message, sweep=sw.to_json(),
        place=None if placed is None else np.round(placed.spot, 5).tolist(),
        placement=None if placed is None else placed.to_json(),
    )  # fmt: skip


def _with_cue(balls, params: Params) -> np.ndarray:
    """A ball-in-hand table: a missing cue ball stands in at the free point nearest the head
    spot (the placement search moves it)."""
    from physics import layouts

    balls = np.array(balls, float)
    if balls.shape == (16, 2) and np.isnan(balls[0]).any():
        balls[0] = layouts.cue_free_spot(balls, layouts.head_spot(params), params)
    return balls


def _table(balls, group: str, params: Params, game) -> Situation:
    """The checked table state, its rules (the game record's, else ``planner.game``) and group."""
    name = params.planner.game
    if game is not None:
        group, name = game.group, game.rules
    game_rules = rules.get(name)
    if group not in game_rules.GROUPS:
        raise BadInput(
            f"unknown group {group!r}", hint=f"use one of {', '.join(game_rules.GROUPS)}"
        )
    balls = table_state.validate(balls, params)
    present = ~np.isnan(balls[:, 0])
    return Situation(balls, present, group, game_rules, game_rules.targets(present, group))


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


def _rank(ev, intents, cfg, among=None) -> np.ndarray:
    """Order of the candidates ``among`` (default all; positions into it): the best expected
    score first (ties: the higher success probability), pot attempts below
    ``cfg.min_pot_chance`` after every other shot when one of those fouls at most ``SAFE_FOUL``
    of the time and, a safety, leaves the opponent at most ``cfg.safety_max_leave`` (a safety
    that leaves an easy pot is no reason to pass up a likely one); where only such safeties
    are left, pots below ``cfg.least_pot_chance`` still give way to them."""
    idx = np.arange(len(intents)) if among is None else np.asarray(among)
    expected, p_success = ev.expected[idx], ev.p_success[idx]
    is_pot = np.array([intents[j] == "pot" for j in idx], bool)
    risky = is_pot & (p_success < cfg.min_pot_chance)
    clean = ~risky & (ev.p_foul[idx] <= SAFE_FOUL)
    sound = clean & (is_pot | (ev.p_handed[idx] <= cfg.safety_max_leave))
    long_odds = is_pot & (p_success < cfg.least_pot_chance)
    if sound.any():
        ranked = np.where(risky, -np.inf, expected)
    elif clean.any():  # only safeties that leave more: they still beat the longest odds
        ranked = np.where(long_odds, -np.inf, expected)
    else:
        ranked = expected
    return np.lexsort((-p_success, -expected, -ranked))


def _intent(pots_as_aimed: bool, p_success: float) -> str:
    """``"pot"`` for a pot attempt, ``"safety"`` for a shot that pots nothing as aimed and
    under noise pots less than ``SAFETY_MAX_CHANCE`` of the time (a shot on a pot's edge, that
    pots more often, is counted as an attempt)."""
    return "pot" if pots_as_aimed or p_success >= SAFETY_MAX_CHANCE else "safety"


def _own_chance(final, pocket, foul, table: Situation, params: Params) -> np.ndarray:
    """The robot's best next-pot chance (cheap estimate) on each table ``final (M, 16, 2)``
    after shots that pocketed ``pocket (M, 16)``."""
    nxt = table.rules.next_targets(final, pocket, foul, table.group)
    return position.position_value(final, nxt, params)


def _opponent_chance(final: np.ndarray, table: Situation, params: Params) -> np.ndarray:
    """The opponent's best next-pot chance (cheap estimate) on each table ``final (M, 16, 2)``
    the robot hands over after a legal shot (a foul is ball in hand, counted by the caller)."""
    targets = table.rules.opponent_targets(final, table.group)
    return position.position_value(final, targets, params)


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
