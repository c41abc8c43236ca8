"""The event-driven simulation of one shot, written for one table and batched with ``vmap``.

State of a ball: centre ``r``, velocity ``v``, slip velocity ``u`` of its contact point with the
cloth (``u = v + ω × (−R ẑ)``, which stands for the spin), and a motion mode:

- ``GONE`` (absent or pocketed), ``STILL``;
- ``ROLLING`` (``u = 0``): ``a = −μ_r g v̂``, at rest after ``|v| / (μ_r g)``;
- ``SLIDING``: ``a = −μ_s g û`` and ``du/dt = −(7/2) μ_s g û``, rolling after ``2|u| / (7 μ_s g)``.

Between events each centre follows its parabola exactly, so every event time is solved in closed
form or bracketed to float64 precision (``physics.roots``): mode changes, cushion lines, pocket
drop lines and jaws (the mouth ends, point cushions), and ball–ball contacts. One loop iteration
finds the earliest event of the shot, advances every ball to it analytically, applies it, and
re-solves only what changed: the events of the one or two balls involved (their 15 pairs each,
their cushions and jaws). Every other cached event time stays valid, because the other parabolas
did not change. A batch runs in lockstep under ``vmap`` until its last shot is at rest.

Collisions (frictionless between balls, seed eq. 1 on the normal): the normal impulse with
restitution ``C_Rb``; spin is kept, so ``u`` changes by the same ``Δv`` — a stun ball leaves at 90°,
a rolling one follows through. Cushions and jaws: the normal component × ``−C_Rw`` (seed eq. 2),
the parallel one unchanged (seed eq. 3) or reduced by Coulomb friction ``μ_c`` when
``cushion_friction > 0``. A pocket takes a ball whose centre crosses its drop line (the line between
the jaws of a corner; the rail line of a side pocket) at most ``v_sink`` fast; a faster one bounces
back off the pocket's back.

Event codes of a ball's "wall" cache: 0–3 cushion lines (y=R, x=L−R, y=W−R, x=R), 4–9 drop line
of pocket 0–5, 10–21 jaw ``2 p + j`` of pocket ``p``.
"""

from __future__ import annotations

import os
from typing import NamedTuple

# One XLA CPU device per core, so that physics.simulator can run a large batch as one queue per
# core (jit alone runs a while loop on one core). It takes effect only if JAX has not started yet.
if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "")
        + f" --xla_force_host_platform_device_count={os.cpu_count() or 1}"
    ).strip()

import jax  # noqa: E402
import jax.numpy as jnp
import numpy as np
from jax import lax

from physics.roots import INF, quadratic_first_crossing, quartic_first_contact

jax.config.update("jax_enable_x64", True)

N_BALLS = 16
GONE, STILL, ROLLING, SLIDING = 0, 1, 2, 3
N_LINES, N_DROPS, N_JAWS = 4, 6, 12
KIND_TRANSITION, KIND_WALL, KIND_PAIR = 0, 1, 2

PAIR_I, PAIR_J = np.triu_indices(N_BALLS, 1)  # 120 unordered pairs
_pair_index = -np.ones((N_BALLS, N_BALLS), np.int64)
_pair_index[PAIR_I, PAIR_J] = np.arange(len(PAIR_I))
_pair_index[PAIR_J, PAIR_I] = np.arange(len(PAIR_I))
PAIRS_OF = np.array([[_pair_index[i, j] for j in range(N_BALLS) if j != i] for i in range(16)])

SPEED_EPS = 1e-9  # m/s: below this a velocity or slip is zero
# A slip this small ends at once, in the state its sliding phase would end in (a slip of
# 1e-4 m/s lasts 15 µs and moves the ball 1 nm): it spares thousands of sub-microsecond events
# when a slowly rolling ball grazes a resting one. Two balls still separate after such a
# contact (for restitution above 0.4, and always under the elastic repeat rule below).
U_SNAP = 1e-4  # m/s
TOUCH_TOL = 1e-9  # m: bodies this close count as touching
LINE_TOL = 1e-10  # m: a centre this close to a line is on it
T_MIN = 1e-12  # s: roots closer than this to now are the contact just handled
EXACT_CONTACTS = 2  # contacts solved exactly per event; the rest of those possible wait
# Collisions of a ball again within this time of its last one are elastic (the "TC model" of
# granular event-driven simulation): it stops inelastic collapse, an endless geometric series of
# ever closer contacts of balls pressed together by friction, and never adds energy.
T_COLLAPSE = 1e-3  # s
# Two rolling balls pressed together (one pushing the other) meet again and again, ever closer
# in time, in an impulse model. Below V_PRESS of approach speed, the slower ball, if it creeps
# slower than V_CREEP (it would stop within 2 mm anyway), stops, and the other bounces off it.
V_PRESS = 5e-3  # m/s
V_CREEP = 2e-2  # m/s
V_WEDGE = 5e-2  # m/s: see apply_event (a ball this slow stops within 13 mm anyway)


class Consts(NamedTuple):
    """Numbers of the kernel, traced (a new value never recompiles)."""

    R: jax.Array
    L: jax.Array
    W: jax.Array
    e_ball: jax.Array
    e_cushion: jax.Array
    mu_cushion: jax.Array
    mu_s: jax.Array
    mu_r: jax.Array
    g: jax.Array
    v_sink: jax.Array
    corner_cut: jax.Array  # rail length removed at a corner pocket, m (0: none)
    side_half: jax.Array  # half-width of a side mouth, m (0: none)
    dt: jax.Array  # path sampling step, s
    max_time: jax.Array  # s: a shot still moving then is stopped (a guard, not physics)
    line_n: jax.Array  # (4, 2) inward normals of the cushion lines
    line_o: jax.Array  # (4,) offsets: on the table n·r - o >= 0
    drop_n: jax.Array  # (6, 2)
    drop_o: jax.Array  # (6,)
    drop_on: jax.Array  # (6,) bool
    pockets: jax.Array  # (6, 2) pocket centres
    jaws: jax.Array  # (12, 2)


def make_consts(params) -> Consts:
    t, b, ph = params.table, params.ball, params.physics
    L, W, R = t.length, t.width, b.radius
    c = t.corner_mouth / np.sqrt(2.0)
    h = t.side_mouth / 2.0
    s2 = 1.0 / np.sqrt(2.0)
    line_n = np.array([[0, 1], [-1, 0], [0, -1], [1, 0]], float)
    line_o = np.array([R, -(L - R), -(W - R), R])
    drop_n = np.array([[s2, s2], [0, 1], [-s2, s2], [-s2, -s2], [0, -1], [s2, -s2]])
    drop_o = np.array([c * s2, 0.0, (c - L) * s2, (c - L - W) * s2, -W, (c - W) * s2])
    corner, side = t.corner_mouth > 0, t.side_mouth > 0
    drop_on = np.array([corner, side, corner, corner, side, corner])
    pockets = np.array([[0, 0], [L / 2, 0], [L, 0], [L, W], [L / 2, W], [0, W]], float)
    jaws = np.array(
        [
            [c, 0], [0, c],
            [L / 2 - h, 0], [L / 2 + h, 0],
            [L - c, 0], [L, c],
            [L, W - c], [L - c, W],
            [L / 2 + h, W], [L / 2 - h, W],
            [c, W], [0, W - c],
        ],
        float,
    )  # fmt: skip
    f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    return Consts(
        R=f(R), L=f(L), W=f(W),
        e_ball=f(ph.restitution_ball), e_cushion=f(ph.restitution_cushion),
        mu_cushion=f(ph.cushion_friction), mu_s=f(ph.sliding_friction),
        mu_r=f(ph.rolling_friction), g=f(ph.gravity), v_sink=f(ph.sink_speed),
        corner_cut=f(c), side_half=f(h), dt=f(ph.time_step), max_time=f(120.0),
        line_n=f(line_n), line_o=f(line_o), drop_n=f(drop_n), drop_o=f(drop_o),
        drop_on=jnp.asarray(drop_on), pockets=f(pockets), jaws=f(jaws),
    )  # fmt: skip


class State(NamedTuple):
    t: jax.Array  # () current time, s
    r: jax.Array  # (16, 2) centres, m
    v: jax.Array  # (16, 2) velocities, m/s
    u: jax.Array  # (16, 2) slip velocities, m/s
    mode: jax.Array  # (16,) int
    t_trans: jax.Array  # (16,) absolute time of the next mode change
    t_wall: jax.Array  # (16,) absolute time of the next cushion / pocket / jaw event
    wall_kind: jax.Array  # (16,) its code
    t_pair: jax.Array  # (120,) absolute time of the next contact of each pair
    last_hit: jax.Array  # (16,) time of each ball's last ball-ball collision
    pair_bound: jax.Array  # (120,) bool: t_pair is a lower bound, to be solved then
    wall_bound: jax.Array  # (16,) bool: t_wall is a lower bound (a jaw), to be solved then
    pocket: jax.Array  # (16,) pocket number, -1
    first_contact: jax.Array  # () ball first touched by the cue ball, -1
    cushion_after: jax.Array  # () bool
    rest_time: jax.Array  # ()
    events: jax.Array  # () number of events applied
    truncated: jax.Array  # () bool: stopped by the guard, not at rest


def _norm(x):
    return jnp.sqrt(x[..., 0] ** 2 + x[..., 1] ** 2)


def _unit(x):
    n = _norm(x)[..., None]
    return jnp.where(n > 0, x / jnp.where(n > 0, n, 1.0), 0.0)


def accelerations(k: Consts, v, u, mode):
    """Centre and slip accelerations of each ball in its mode: ``(a_v, a_u)``, each ``(..., 2)``."""
    slide = (mode == SLIDING)[..., None]
    roll = (mode == ROLLING)[..., None]
    a_slide = -k.mu_s * k.g * _unit(u)
    a_v = jnp.where(slide, a_slide, jnp.where(roll, -k.mu_r * k.g * _unit(v), 0.0))
    a_u = jnp.where(slide, 3.5 * a_slide, 0.0)
    return a_v, a_u


def transition_delay(k: Consts, v, u, mode):
    """Time from now to each ball's next mode change (inf when still or gone)."""
    slide = 2.0 * _norm(u) / (7.0 * k.mu_s * k.g)
    roll = _norm(v) / (k.mu_r * k.g)
    return jnp.where(mode == SLIDING, slide, jnp.where(mode == ROLLING, roll, INF))


def settle(v, u):
    """End a negligible slip now, as its sliding phase would end: rolling, ``Δv = −2/7 u``."""
    tiny_slip = (_norm(u) < U_SNAP)[..., None]
    v = jnp.where(tiny_slip, v - (2.0 / 7.0) * u, v)
    return v, jnp.where(tiny_slip, 0.0, u)


def mode_of(v, u, present):
    moving = _norm(v) > SPEED_EPS
    slipping = _norm(u) > SPEED_EPS
    return jnp.where(
        ~present, GONE, jnp.where(slipping, SLIDING, jnp.where(moving, ROLLING, STILL))
    )


def _rail_in_mouth(k: Consts, line, s):
    """Whether rail coordinate ``s`` along cushion line ``line`` lies in a pocket mouth."""
    length = jnp.where(line % 2 == 0, k.L, k.W)
    corner = (s < k.corner_cut) | (s > length - k.corner_cut)
    side = (line % 2 == 0) & (jnp.abs(s - 0.5 * k.L) < k.side_half)
    return corner | side


def in_mouth_region(k: Consts, r):
    """Whether a centre is on or past a cushion line: only then can it reach a jaw."""
    d0 = k.line_n @ r - k.line_o
    return jnp.any(d0 < LINE_TOL)


def nearest_jaws(k: Consts, r):
    """Jaw indices (2,) of the pocket nearest to centre ``r``."""
    return 2 * jnp.argmin(_norm(k.pockets - r)) + jnp.arange(2)


def wall_event(k: Consts, r, v, a, mode, horizon, t_jaw, jaw_bound):
    """Next cushion-line, drop-line or jaw event of one ball: ``(delay, code, bound)``.

    ``t_jaw`` (2,): contact delays with the jaws of the nearest pocket, solved with the pairs
    (``_contact_delays``); ``jaw_bound`` (2,) marks a delay that is only a lower bound.
    """
    moving = (mode == ROLLING) | (mode == SLIDING)
    # Lines: cushions (0-3) and pocket drop lines (4-9).
    n = jnp.concatenate([k.line_n, k.drop_n])
    o = jnp.concatenate([k.line_o, k.drop_o])
    d0 = n @ r - o
    dv = n @ v
    da = n @ a
    t_line = quadratic_first_crossing(d0, dv, da, horizon, T_MIN)
    # A centre on a cushion line heading out: a bounce now, unless it is entering a mouth.
    s0 = jnp.where(jnp.arange(4) % 2 == 0, r[0], r[1])
    on_line = (jnp.abs(d0[:4]) <= LINE_TOL) & (dv[:4] < 0)
    bounce_now = on_line & ~_rail_in_mouth(k, jnp.arange(4), s0)
    t_line = t_line.at[:4].set(jnp.where(bounce_now, 0.0, t_line[:4]))
    on_drop = (jnp.abs(d0[4:]) <= LINE_TOL) & (dv[4:] < 0)
    t_line = t_line.at[4:].set(jnp.where(on_drop, 0.0, t_line[4:]))
    t_line = t_line.at[4:].set(jnp.where(k.drop_on, t_line[4:], INF))
    times = jnp.concatenate([t_line, t_jaw])
    codes = jnp.concatenate([jnp.arange(N_LINES + N_DROPS), N_LINES + N_DROPS + nearest_jaws(k, r)])
    bound = jnp.concatenate([jnp.zeros(N_LINES + N_DROPS, bool), jaw_bound])
    best = jnp.argmin(times)
    delay = jnp.where(moving, times[best], INF)
    return delay, codes[best], bound[best]


def _chord_screen(p0, p1, p2, dist, horizon):
    """Exact "no contact in [0, H]" test and a lower bound on the contact time.

    The relative path ``p0 + p1 t + p2 t²`` stays within ``|p2| H² / 4`` of its chord, so it can
    only come within ``dist`` of the origin if the chord does within ``dist + |p2| H² / 4``.
    """
    h = jnp.where(jnp.isfinite(horizon), horizon, 0.0)
    end = p0 + p1 * h[..., None] + p2 * (h * h)[..., None]
    seg = end - p0
    seg2 = jnp.sum(seg * seg, -1)
    lam = jnp.clip(-jnp.sum(p0 * seg, -1) / jnp.where(seg2 > 0, seg2, 1.0), 0.0, 1.0)
    closest = p0 + seg * lam[..., None]
    reach = dist + _norm(p2) * h * h / 4.0 + TOUCH_TOL
    possible = jnp.sum(closest * closest, -1) <= reach * reach
    # Lower bound: the gap closes at most at |p1| + 2|p2| t.
    d0 = _norm(p0)
    gap = jnp.maximum(d0 - dist, 0.0)
    b, a = _norm(p1), _norm(p2)
    t_lb = 2.0 * gap / (b + jnp.sqrt(b * b + 4.0 * a * gap) + 1e-300)
    # A second exact test and bound: the distance is at least the projection on the first line of
    # centres, d0 + ṙ t + q t². It matters for bodies touching now and moving apart, which the
    # bound above puts at 0: they cannot meet before that projection falls back to ``dist``.
    n0 = p0 / jnp.where(d0 > 0, d0, 1.0)[..., None]
    rdot = jnp.sum(n0 * p1, -1)
    q = jnp.sum(n0 * p2, -1)
    closing_now = (d0 - dist <= TOUCH_TOL) & (rdot <= 0)
    t_proj = jnp.where(
        closing_now, 0.0, quadratic_first_crossing(d0 - dist, rdot, 2.0 * q, h, 0.0)
    )
    possible = possible & jnp.isfinite(t_proj)
    return possible, jnp.minimum(jnp.maximum(t_lb, jnp.where(possible, t_proj, 0.0)), h)


def _smallest(x, count: int):
    """Indices of the ``count`` smallest entries of ``x`` (1-D), by repeated argmin: on the CPU
    this is several times faster than ``lax.top_k`` for a few of a few dozen."""
    ids = jnp.arange(x.shape[-1])
    picks = []
    for _ in range(count):
        i = jnp.argmin(x)
        picks.append(i)
        x = jnp.where(ids == i, INF, x)
    return jnp.stack(picks)


def _contact_delays(k: Consts, s: State, a_v, pidx, balls, keep_pair, keep_ball, force):
    """Delays of the pair contacts ``pidx`` (M,) and of the jaws of ``balls`` (2,).

    Every candidate is screened exactly (``_chord_screen``); the ``EXACT_CONTACTS`` with the
    earliest lower bounds are solved exactly, any other candidate that passed keeps its lower
    bound, marked, and is solved when that time comes (a "recheck" event, no collision).
    Returns ``(t_pairs (M,), bound_pairs (M,), t_jaws (2, 2), bound_jaws (2, 2))``.
    """
    i = jnp.asarray(PAIR_I)[pidx]
    j = jnp.asarray(PAIR_J)[pidx]
    moving = (s.mode == ROLLING) | (s.mode == SLIDING)
    valid_pair = (s.mode[i] != GONE) & (s.mode[j] != GONE) & (moving[i] | moving[j]) & keep_pair
    jaw_ids = jax.vmap(lambda r: nearest_jaws(k, r))(s.r[balls])  # (2, 2)
    jaw_pts = k.jaws[jaw_ids].reshape(-1, 2)
    owner = jnp.repeat(balls, 2)
    near_mouth = jax.vmap(lambda r: in_mouth_region(k, r))(s.r[owner])
    valid_jaw = (
        moving[owner] & near_mouth & jnp.repeat(k.drop_on[jaw_ids[:, 0] // 2] & keep_ball, 2)
    )
    p0 = jnp.concatenate([s.r[j] - s.r[i], s.r[owner] - jaw_pts])
    p1 = jnp.concatenate([s.v[j] - s.v[i], s.v[owner]])
    p2 = jnp.concatenate([0.5 * (a_v[j] - a_v[i]), 0.5 * a_v[owner]])
    dist = jnp.concatenate([jnp.full(i.shape, 2.0 * k.R), jnp.full(owner.shape, k.R)])
    horizon = jnp.concatenate(
        [jnp.minimum(s.t_trans[i], s.t_trans[j]), s.t_trans[owner]]
    ) - s.t
    valid = jnp.concatenate([valid_pair, valid_jaw])
    possible, t_lb = _chord_screen(p0, p1, p2, dist, horizon)
    possible = possible & valid & (horizon > 0)
    # A candidate whose bound has come due (``force``) is solved now, whatever the others' bounds:
    # among equal bounds it might lose again and again.
    pick = _smallest(jnp.where(possible, jnp.where(force, -1.0, t_lb), INF), EXACT_CONTACTS)
    t_exact = quartic_first_contact(
        p0[pick], p1[pick], p2[pick], dist[pick], horizon[pick], TOUCH_TOL
    )
    chosen = jnp.zeros(possible.shape, bool).at[pick].set(possible[pick])
    t = jnp.where(possible, t_lb, INF).at[pick].set(jnp.where(possible[pick], t_exact, INF))
    bound = possible & ~chosen
    m = i.shape[0]
    return t[:m], bound[:m], t[m:].reshape(2, 2), bound[m:].reshape(2, 2)


def _refresh(k: Consts, s: State, balls, force_pair=-1, force_jaws=False) -> State:
    """Re-solve every event of ``balls`` (indices (2,)): mode change, walls, their pairs.

    ``force_pair`` (a pair index) or ``force_jaws`` (the jaws of ``balls[0]``): a lower bound that
    has come due, to be solved exactly in this refresh."""
    a_v, _ = accelerations(k, s.v, s.u, s.mode)
    t_trans = s.t_trans.at[balls].set(
        s.t + transition_delay(k, s.v[balls], s.u[balls], s.mode[balls])
    )
    s = s._replace(t_trans=t_trans)
    # Each candidate once: a single-ball event names its ball twice, and a pair event's pair is
    # among the pairs of both its balls. Duplicates would waste exact solves and make the scatter
    # below pick between differing copies.
    pidx = jnp.asarray(PAIRS_OF)[balls].reshape(-1)
    dup = balls[0] == balls[1]
    ab = jnp.asarray(_pair_index)[balls[0], balls[1]]
    n_of = N_BALLS - 1
    keep_pair = jnp.concatenate([jnp.ones(n_of, bool), ~dup & (pidx[n_of:] != ab)])
    keep_ball = jnp.stack([jnp.array(True), ~dup])
    force = jnp.concatenate([pidx == force_pair, jnp.stack([force_jaws, force_jaws]),
                             jnp.zeros(2, bool)])
    t_pairs, bound_pairs, t_jaws, bound_jaws = _contact_delays(
        k, s, a_v, pidx, balls, keep_pair, keep_ball, force
    )
    horizon = s.t_trans[balls] - s.t
    delay, code, wall_bound = jax.vmap(
        lambda r, v, a, m, h, tj, bj: wall_event(k, r, v, a, m, h, tj, bj)
    )(s.r[balls], s.v[balls], a_v[balls], s.mode[balls], horizon, t_jaws, bound_jaws)
    prow = jnp.where(keep_pair, pidx, len(PAIR_I))  # out of range: dropped
    brow = jnp.where(keep_ball, balls, N_BALLS)
    return s._replace(
        t_wall=s.t_wall.at[brow].set(s.t + delay, mode="drop"),
        wall_kind=s.wall_kind.at[brow].set(code, mode="drop"),
        wall_bound=s.wall_bound.at[brow].set(wall_bound, mode="drop"),
        t_pair=s.t_pair.at[prow].set(s.t + t_pairs, mode="drop"),
        pair_bound=s.pair_bound.at[prow].set(bound_pairs, mode="drop"),
    )


def initial_state(k: Consts, balls, angle, speed) -> State:
    """A shot: the cue ball (0) launched centre-struck (``u = v``: no spin) at ``speed``."""
    present = ~jnp.isnan(balls[:, 0])
    r = jnp.where(present[:, None], balls, 0.0)
    v = jnp.zeros((N_BALLS, 2)).at[0].set(speed * jnp.stack([jnp.cos(angle), jnp.sin(angle)]))
    v = jnp.where(present[:, None], v, 0.0)
    u = v
    mode = mode_of(v, u, present)
    s = State(
        t=jnp.zeros(()), r=r, v=v, u=u, mode=mode,
        t_trans=jnp.full((N_BALLS,), INF), t_wall=jnp.full((N_BALLS,), INF),
        wall_kind=jnp.zeros((N_BALLS,), int), t_pair=jnp.full((len(PAIR_I),), INF),
        last_hit=jnp.full((N_BALLS,), -INF), pair_bound=jnp.zeros((len(PAIR_I),), bool),
        wall_bound=jnp.zeros((N_BALLS,), bool),
        pocket=jnp.full((N_BALLS,), -1, int), first_contact=jnp.array(-1, int),
        cushion_after=jnp.array(False), rest_time=jnp.zeros(()), events=jnp.zeros((), int),
        truncated=jnp.array(False),
    )  # fmt: skip
    # Only the cue ball moves: its events are every event there is.
    return _refresh(k, s, jnp.array([0, 0]))


def next_event(s: State):
    """``(time, kind, index)`` of the earliest pending event."""
    cands = jnp.stack([jnp.min(s.t_trans), jnp.min(s.t_wall), jnp.min(s.t_pair)])
    kind = jnp.argmin(cands)
    index = jnp.stack([jnp.argmin(s.t_trans), jnp.argmin(s.t_wall), jnp.argmin(s.t_pair)])[kind]
    return cands[kind], kind, index


def advance(k: Consts, s: State, t_new) -> State:
    """Every ball along its parabola to ``t_new``."""
    dt = t_new - s.t
    a_v, a_u = accelerations(k, s.v, s.u, s.mode)
    r = s.r + s.v * dt + 0.5 * a_v * dt * dt
    return s._replace(t=t_new, r=r, v=s.v + a_v * dt, u=s.u + a_u * dt)


def _bounce(k: Consts, v, u, n):
    """Cushion or jaw with inward normal ``n``: new ``(v, u)``."""
    vn = jnp.dot(v, n)
    vt = v - vn * n
    dv_n = -(1.0 + k.e_cushion) * jnp.minimum(vn, 0.0) * n
    vt_len = _norm(vt)
    friction = jnp.minimum(k.mu_cushion * (1.0 + k.e_cushion) * jnp.maximum(-vn, 0.0), vt_len)
    dv = dv_n - friction * _unit(vt)
    return v + dv, u + dv


def apply_event(k: Consts, s: State, kind, index) -> State:
    """Apply the event ``(kind, index)`` at the current time; re-solve what it changed."""
    a = jnp.where(kind == KIND_PAIR, jnp.asarray(PAIR_I)[index], index)
    b = jnp.where(kind == KIND_PAIR, jnp.asarray(PAIR_J)[index], index)
    pair = jnp.stack([a, b])
    recheck = jnp.where(kind == KIND_PAIR, s.pair_bound[index],
                        (kind == KIND_WALL) & s.wall_bound[a])
    v, u, r = s.v, s.u, s.r
    present = s.mode != GONE

    # Mode change: slip ends (rolling) or the ball stops.
    was_sliding = s.mode[a] == SLIDING
    va_t = jnp.where(was_sliding, v[a], 0.0)
    v_t, u_t = v.at[a].set(va_t), u.at[a].set(0.0)

    # Ball-ball: normal impulse, spin kept.
    n = _unit(r[b] - r[a])
    vn = jnp.dot(v[a] - v[b], n)
    recent = (s.t - s.last_hit[a] < T_COLLAPSE) | (s.t - s.last_hit[b] < T_COLLAPSE)
    e = jnp.where(recent, 1.0, k.e_ball)
    jmp = 0.5 * (1.0 + e) * jnp.maximum(vn, 0.0) * n
    v_p = v.at[a].add(-jmp).at[b].add(jmp)
    u_p = u.at[a].add(-jmp).at[b].add(jmp)
    # Resting contact: a creeping ball pressed by another at walking pace stops, and the other
    # bounces off it (see V_PRESS).
    speed_a, speed_b = _norm(v[a]), _norm(v[b])
    pressed = vn < V_PRESS
    hold_b = pressed & (speed_b < V_CREEP) & (speed_b <= speed_a)
    hold_a = pressed & (speed_a < V_CREEP) & (speed_a < speed_b)
    rebound = (1.0 + e) * jnp.maximum(vn, 0.0) * n
    v_hb = v.at[a].add(-rebound).at[b].set(0.0)
    u_hb = u.at[a].add(-rebound).at[b].set(0.0)
    v_ha = v.at[b].add(rebound).at[a].set(0.0)
    u_ha = u.at[b].add(rebound).at[a].set(0.0)
    # Pressed again within T_COLLAPSE with neither creeping (a sliding ball driven by its slip
    # into one it grazes): the impulse model has nothing to part them, so they part at V_PRESS,
    # the energy that costs taken from their tangential relative motion (total energy unchanged).
    # Without enough tangential motion, and after a hold that recurs (a ball sliding along one
    # that stopped), their slips end at once, as sliding would end them.
    t_hat = jnp.stack([-n[1], n[0]])
    vt = jnp.dot(v[a] - v[b], t_hat)
    dke = 0.25 * (V_PRESS * V_PRESS - vn * vn)  # per unit mass, for equal masses
    disc = vt * vt - 4.0 * dke
    jn = 0.5 * (vn + V_PRESS)
    jt = 0.5 * (vt - jnp.sign(vt) * jnp.sqrt(jnp.maximum(disc, 0.0)))
    glide = pressed & recent & ~hold_a & ~hold_b & (disc >= 0)
    dv = jn * n + jt * t_hat
    v_g, u_g = v.at[a].add(-dv).at[b].add(dv), u.at[a].add(-dv).at[b].add(dv)
    v_p = jnp.where(hold_b, v_hb, jnp.where(hold_a, v_ha, v_p))
    u_p = jnp.where(hold_b, u_hb, jnp.where(hold_a, u_ha, u_p))
    v_p = jnp.where(glide, v_g, v_p)
    u_p = jnp.where(glide, u_g, u_p)
    # Held again within T_COLLAPSE while slower than V_WEDGE: a ball wedged between held ones
    # (it would bounce to and fro between them, thousands of times in no time) stops too.
    wedged = (hold_a | hold_b) & recent & (jnp.maximum(speed_a, speed_b) < V_WEDGE)
    snap = pressed & recent & ~glide
    v_p = jnp.where(snap, v_p.at[pair].add(-(2.0 / 7.0) * u_p[pair]), v_p)
    u_p = jnp.where(snap, u_p.at[pair].set(0.0), u_p)
    v_p = jnp.where(wedged, v_p.at[pair].set(0.0), v_p)
    u_p = jnp.where(wedged, u_p.at[pair].set(0.0), u_p)

    # Walls.
    code = s.wall_kind[a]
    is_line = code < N_LINES
    is_drop = (code >= N_LINES) & (code < N_LINES + N_DROPS)
    is_jaw = code >= N_LINES + N_DROPS
    line = jnp.clip(code, 0, N_LINES - 1)
    s_rail = jnp.where(line % 2 == 0, r[a, 0], r[a, 1])
    mouth = is_line & _rail_in_mouth(k, line, s_rail)
    drop = jnp.clip(code - N_LINES, 0, N_DROPS - 1)
    jaw = jnp.clip(code - N_LINES - N_DROPS, 0, N_JAWS - 1)
    normal = jnp.where(
        is_line, k.line_n[line], jnp.where(is_drop, k.drop_n[drop], _unit(r[a] - k.jaws[jaw]))
    )
    sinks = is_drop & (_norm(v[a]) <= k.v_sink)
    bounces = (is_line & ~mouth) | is_jaw | (is_drop & ~sinks)
    vb, ub = _bounce(k, v[a], u[a], normal)
    vb = jnp.where(bounces, vb, jnp.where(sinks, 0.0, v[a]))
    ub = jnp.where(bounces, ub, jnp.where(sinks, 0.0, u[a]))
    v_w, u_w = v.at[a].set(vb), u.at[a].set(ub)

    is_t, is_w, is_p = kind == KIND_TRANSITION, kind == KIND_WALL, kind == KIND_PAIR
    # A recheck changes nothing but the re-solved event times.
    is_w, is_p = is_w & ~recheck, is_p & ~recheck
    v_w = jnp.where(recheck, v, v_w)
    u_w = jnp.where(recheck, u, u_w)
    v = jnp.where(is_t, v_t, jnp.where(is_w, v_w, jnp.where(is_p, v_p, v)))
    u = jnp.where(is_t, u_t, jnp.where(is_w, u_w, jnp.where(is_p, u_p, u)))
    # Only the balls of this event change: settling or re-moding any other ball here would leave
    # its cached events stale (a ball switched to rolling whose slide-end timer then stops it).
    vs, us = settle(v[pair], u[pair])
    v, u = v.at[pair].set(vs), u.at[pair].set(us)
    gone = is_w & sinks
    present = present.at[a].set(present[a] & ~gone)
    pocket = s.pocket.at[a].set(jnp.where(gone, drop, s.pocket[a]))
    mode = s.mode.at[pair].set(mode_of(v[pair], u[pair], present[pair]))

    last_hit = jnp.where(is_p, s.last_hit.at[a].set(s.t).at[b].set(s.t), s.last_hit)
    cue_hit = is_p & (a == 0) & (s.first_contact < 0)
    first = jnp.where(cue_hit, b, s.first_contact)
    cushion = s.cushion_after | (is_w & (bounces & ~is_drop) & (s.first_contact >= 0))
    s = s._replace(
        v=v, u=u, mode=mode, pocket=pocket, first_contact=first, cushion_after=cushion,
        last_hit=last_hit,
        events=s.events + 1,
    )
    # A pair event touches two balls; a single-ball event re-solves that ball only.
    s = s._replace(t_trans=s.t_trans.at[a].set(INF), t_wall=s.t_wall.at[a].set(INF))
    force_pair = jnp.where(recheck & (kind == KIND_PAIR), index, -1)
    force_jaws = recheck & (kind == KIND_WALL)
    return _refresh(k, s, pair, force_pair, force_jaws)


def run(k: Consts, s: State, max_events: int, sample_times=None):
    """Events until rest (or ``max_events``). With ``sample_times`` (T,), also the centres then."""
    record = sample_times is not None

    def cond(carry):
        return _still_running(k, carry[0], max_events)

    def body(carry):
        s, paths = carry
        t_next, kind, index = next_event(s)
        if record:
            a_v, _ = accelerations(k, s.v, s.u, s.mode)
            tau = sample_times - s.t
            take = (tau >= 0) & (sample_times < t_next)
            pos = s.r[None] + s.v[None] * tau[:, None, None] + (
                0.5 * a_v[None] * (tau * tau)[:, None, None]
            )
            pos = jnp.where((s.mode != GONE)[None, :, None], pos, jnp.nan)
            paths = jnp.where(take[:, None, None], pos, paths)
        s = advance(k, s, t_next)
        s = apply_event(k, s, kind, index)
        return s._replace(rest_time=t_next), paths

    paths0 = jnp.zeros((0 if not record else sample_times.shape[0], N_BALLS, 2))
    s, paths = lax.while_loop(cond, body, (s, paths0))
    t_next, _, _ = next_event(s)
    s = s._replace(truncated=jnp.isfinite(t_next))
    if record:
        final = jnp.where((s.mode != GONE)[None, :, None], s.r[None], jnp.nan)
        paths = jnp.where((sample_times >= s.rest_time)[:, None, None], final, paths)
    return s, paths


def _still_running(k: Consts, s: State, max_events: int):
    t_next, _, _ = next_event(s)
    return jnp.isfinite(t_next) & (s.events < max_events) & (t_next <= k.max_time)


def _step(k: Consts, s: State, max_events: int) -> State:
    """One event of one shot, or nothing when the shot is over."""
    t_next, kind, index = next_event(s)
    going = _still_running(k, s, max_events)
    s2 = apply_event(k, advance(k, s, t_next), kind, index)._replace(rest_time=t_next)
    return jax.tree.map(lambda new, old: jnp.where(going, new, old), s2, s)


class Outcome(NamedTuple):
    final: jax.Array  # (Q, 16, 2)
    pocket: jax.Array  # (Q, 16)
    first_contact: jax.Array  # (Q,)
    cushion_after: jax.Array  # (Q,)
    rest_time: jax.Array  # (Q,)
    events: jax.Array  # (Q,)
    truncated: jax.Array  # (Q,)


def run_queue(k: Consts, balls, angles, speeds, n, lanes: int, max_events: int,
              refill_every: int = 4) -> Outcome:
    """Shots ``0..n-1`` of ``angles, speeds`` ((Q,) each) on ``lanes`` shots at a time.

    A work queue instead of one lockstep batch: a lane whose shot has come to rest takes the next
    shot of the queue (checked every ``refill_every`` events), so a long break does not keep
    every finished lane idle. Results are identical to simulating each shot alone.
    """
    q = angles.shape[0]
    step = jax.vmap(lambda s: _step(k, s, max_events))
    init = jax.vmap(lambda a, v: initial_state(k, balls, a, v))
    running = jax.vmap(lambda s: _still_running(k, s, max_events))
    # Stopped by the guard: events still pending, but too many or too late.
    unfinished = jax.vmap(lambda s: jnp.isfinite(next_event(s)[0]))

    def write(out: Outcome, shot, s: State, mask) -> Outcome:
        row = jnp.where(mask, shot, q)  # row q is a dump for lanes with nothing to write
        final = jnp.where((s.mode != GONE)[..., None], s.r, jnp.nan)
        vals = Outcome(final, s.pocket, s.first_contact, s.cushion_after, s.rest_time,
                       s.events, unfinished(s))
        return jax.tree.map(lambda o, x: o.at[row].set(x, mode="drop"), out, vals)

    fills = max(1, lanes // refill_every)  # fresh states made per refill, at most

    def refill(carry):
        s, shot, ptr, out = carry
        done = (shot < 0) | ~running(s)
        out = write(out, shot, s, done & (shot >= 0))
        rank = jnp.cumsum(done) - 1  # among the free lanes
        take = done & (ptr + rank < n) & (rank < fills)
        # The k-th lane taken gets shot ptr + k; only those lanes get a fresh state computed.
        slots = jnp.nonzero(take, size=fills, fill_value=lanes)[0]
        ids = ptr + jnp.arange(fills)
        fresh = init(angles[jnp.clip(ids, 0, q - 1)], speeds[jnp.clip(ids, 0, q - 1)])
        s = jax.tree.map(lambda o, f: o.at[slots].set(f, mode="drop"), s, fresh)
        shot = jnp.where(done, -1, shot).at[slots].set(ids, mode="drop")
        return s, shot, ptr + jnp.sum(take), out

    def cond(carry):
        it, (s, shot, ptr, out) = carry
        return (ptr < n) | jnp.any((shot >= 0) & running(s))

    def any_done(inner):
        s, shot, ptr, out = inner
        return jnp.any((shot < 0) | ~running(s))

    def body(carry):
        it, inner = carry
        # Refill only when a lane is free: fresh states cost as much as an event.
        inner = lax.cond((it % refill_every == 0) & any_done(inner), refill, lambda c: c, inner)
        s, shot, ptr, out = inner
        return it + 1, (step(s), shot, ptr, out)

    s0 = init(jnp.zeros(lanes), jnp.zeros(lanes))
    out0 = Outcome(
        final=jnp.full((q, N_BALLS, 2), jnp.nan), pocket=jnp.full((q, N_BALLS), -1),
        first_contact=jnp.full((q,), -1), cushion_after=jnp.zeros((q,), bool),
        rest_time=jnp.zeros((q,)), events=jnp.zeros((q,), int), truncated=jnp.zeros((q,), bool),
    )  # fmt: skip
    carry = (jnp.zeros((), int), (s0, jnp.full((lanes,), -1), jnp.zeros((), int), out0))
    _, (s, shot, _, out) = lax.while_loop(cond, body, carry)
    return write(out, shot, s, shot >= 0)
