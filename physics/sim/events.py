"""Event times: when each ball next changes mode, meets a cushion line, a drop line, a jaw's
rounded nose or a pocket facing, and when each pair of balls next touches, and the re-solving
of the cached times an event changed (``refresh``).

Between events each centre follows its parabola exactly, so every event time is solved in closed
form or bracketed to float64 precision (``physics.roots``). After an event only what changed is
re-solved: the events of the one or two balls involved (their 15 pairs each, their cushions and
jaws). Every other cached time stays valid, because the other parabolas did not change. Pair and
jaw contacts are first screened exactly (``_chord_screen``); the ``EXACT_CONTACTS`` earliest are
solved exactly, any other keeps a marked lower bound and is solved when that time comes (a
"recheck" event).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from physics.roots import INF, quadratic_first_crossing, quartic_first_contact
from physics.sim.motion import accelerations, norm, transition_delay
from physics.sim.state import (
    GONE,
    N_BALLS,
    N_DROPS,
    N_JAWS,
    N_LINES,
    PAIR_I,
    PAIR_INDEX,
    ROLLING,
    SLIDING,
    Consts,
    State,
)

TOUCH_TOL = 1e-9  # m: bodies this close count as touching
LINE_TOL = 1e-10  # m: a centre this close to a line is on it
T_MIN = 1e-12  # s: roots closer than this to now are the contact just handled
EXACT_CONTACTS = 2  # contacts solved exactly per event; the rest of those possible wait


def rail_in_mouth(k: Consts, line, s):
    """Whether rail coordinate ``s`` along cushion line ``line`` lies in a pocket mouth."""
    length = jnp.where(line % 2 == 0, k.L, k.W)
    corner = (s < k.corner_gap) | (s > length - k.corner_gap)
    side = (line % 2 == 0) & (jnp.abs(s - 0.5 * k.L) < k.side_gap)
    return corner | side


def _rows_dot(m, x):
    """``m @ x`` for a few rows ``m`` (M, 2) and one vector ``x`` (2,), written out: batched, a
    matrix–vector ``dot`` (the table's lines, or rows gathered per shot) is a library call on
    the CPU, several times costlier per event than the element-wise sum."""
    return m[:, 0] * x[0] + m[:, 1] * x[1]


def in_mouth_region(k: Consts, r):
    """Whether a centre is on or past a cushion line: only then can it reach a jaw or facing."""
    d0 = _rows_dot(k.line_n, r) - k.line_o
    return jnp.any(d0 < LINE_TOL)


def argmin(x):
    """``jnp.argmin`` over the last axis (the first of equal minima; ``x`` without NaN), as two
    plain reductions, the minimum, then the least index holding it: on the CPU XLA's
    (value, index) reduction of ``argmin`` is several times slower (25 against 3.4 µs over
    48 lanes × 120 pairs). For arrays already in memory (the state's event times): of a value
    computed in the same fusion, the two reductions could each recompute it."""
    m = jnp.min(x, axis=-1, keepdims=True)
    n = x.shape[-1]
    ids = lax.broadcasted_iota(int, x.shape, x.ndim - 1)
    return jnp.minimum(jnp.min(jnp.where(x == m, ids, n), axis=-1), n - 1)


def nearest_jaws(k: Consts, r):
    """Jaw indices (2,) of the pocket nearest to centre ``r``."""
    return 2 * argmin(norm(k.pockets - r)) + jnp.arange(2)


def facing_delays(k: Consts, r, v, a, facings, horizon):
    """Delays (2,) until one ball's centre meets the contact lines of ``facings`` (2,), ``R``
    inside each facing, where the contact point lies on it: the one falling crossing of each
    line (a parabola crosses a line falling at most once), kept if it lands on the facing."""
    n, o = k.facing_n[facings], k.facing_o[facings]
    d0 = _rows_dot(n, r) - o
    dv = _rows_dot(n, v)
    t = quadratic_first_crossing(d0, dv, _rows_dot(n, a), horizon, T_MIN)
    t = jnp.where((jnp.abs(d0) <= LINE_TOL) & (dv < 0), 0.0, t)  # on it and heading in
    tt = jnp.where(jnp.isfinite(t), t, 0.0)
    f = k.facing_dir[facings]
    along = _rows_dot(f, r) + _rows_dot(f, v) * tt + 0.5 * _rows_dot(f, a) * tt * tt
    on_face = (along >= k.facing_lo[facings]) & (along <= k.facing_hi[facings])
    return jnp.where(on_face & in_mouth_region(k, r), t, INF)


def wall_event(k: Consts, r, v, a, mode, horizon, t_jaw, jaw_bound):
    """Next cushion-line, drop-line, jaw or facing event of one ball: ``(delay, code, bound)``.

    ``t_jaw`` (2,): contact delays with the jaws of the nearest pocket, solved with the pairs
    (``contact_candidates``, ``contact_times``); ``jaw_bound`` (2,) marks a delay that is only
    a lower bound. The facings of the same pocket are solved here, in closed form.
    """
    moving = (mode == ROLLING) | (mode == SLIDING)
    # Lines: the cushions (0-3) and the drop line of the nearest pocket only (a deep throat's
    # line, drawn on, could cross the throat of the pocket beside it; the other five are not
    # solved at all).
    jaws = nearest_jaws(k, r)
    pocket = jaws[0] // 2
    n = jnp.concatenate([k.line_n, k.drop_n[pocket][None]])
    o = jnp.concatenate([k.line_o, k.drop_o[pocket][None]])
    d0 = _rows_dot(n, r) - o
    dv = _rows_dot(n, v)
    da = _rows_dot(n, a)
    t_line = quadratic_first_crossing(d0, dv, da, horizon, T_MIN)
    # A centre on a line heading out: a bounce now, unless it is entering a mouth; on the drop
    # line, the drop now.
    s0 = jnp.where(jnp.arange(4) % 2 == 0, r[0], r[1])
    on_line = (jnp.abs(d0) <= LINE_TOL) & (dv < 0)
    now = on_line & jnp.concatenate([~rail_in_mouth(k, jnp.arange(4), s0), jnp.ones(1, bool)])
    t_line = jnp.where(now, 0.0, t_line)
    t_line = t_line.at[4].set(jnp.where(k.drop_on[pocket], t_line[4], INF))
    t_face = facing_delays(k, r, v, a, jaws, horizon)
    times = jnp.concatenate([t_line, t_jaw, t_face])
    first_jaw = N_LINES + N_DROPS
    codes = jnp.concatenate([jnp.arange(N_LINES), N_LINES + pocket[None], first_jaw + jaws,
                             first_jaw + N_JAWS + jaws])  # fmt: skip
    bound = jnp.concatenate([jnp.zeros(N_LINES + 1, bool), jaw_bound, jnp.zeros(2, bool)])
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
    reach = dist + norm(p2) * h * h / 4.0 + TOUCH_TOL
    possible = jnp.sum(closest * closest, -1) <= reach * reach
    # Lower bound: the gap closes at most at |p1| + 2|p2| t.
    d0 = norm(p0)
    gap = jnp.maximum(d0 - dist, 0.0)
    b, a = norm(p1), norm(p2)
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


class Candidates(NamedTuple):
    """The contacts ``contact_candidates`` screened: which are possible, their lower bounds, the
    ``EXACT_CONTACTS`` picked to solve exactly (``exact``: the quartics' arguments) and which of
    those are possible (the others' exact times are not used)."""

    possible: jax.Array  # (36,)
    t_lb: jax.Array  # (36,)
    pick: jax.Array  # (EXACT_CONTACTS,)
    exact: tuple  # (p0, p1, p2, dist, horizon) of the picks
    solve: jax.Array  # (EXACT_CONTACTS,) bool


def contact_candidates(k: Consts, s: State, a_v, balls, keep_pair, keep_ball, force):
    """Delays of the contacts of ``balls`` (2,) with every ball (2 × 16 candidates, ``keep_pair``
    (32,) says which are pairs to solve) and with the jaws of their nearest pockets.

    Every candidate is screened exactly (``_chord_screen``); the ``EXACT_CONTACTS`` with the
    earliest lower bounds are solved exactly, any other candidate that passed keeps its lower
    bound, marked, and is solved when that time comes (a "recheck" event, no collision).
    A pair's relative motion is taken from ball ``balls[m]`` to the other ball (the reverse of
    the pair's own ``i → j`` when the other ball is ``i``: the screen and the contact time do not
    depend on the sign, exactly), so the arrays of all 16 balls are read whole, not gathered.
    Returns the ``Candidates``; ``contact_times`` makes of them and the exact times
    ``(t_pairs (2, 16), bound_pairs (2, 16), t_jaws (2, 2), bound_jaws (2, 2))``.
    """
    moving = (s.mode == ROLLING) | (s.mode == SLIDING)
    mine, mine_moving = s.mode[balls] != GONE, moving[balls]
    valid_pair = (
        (s.mode[None] != GONE) & mine[:, None] & (moving[None] | mine_moving[:, None])
    ).reshape(-1) & keep_pair
    jaw_ids = jax.vmap(lambda r: nearest_jaws(k, r))(s.r[balls])  # (2, 2)
    jaw_pts = k.jaws[jaw_ids].reshape(-1, 2)
    owner = jnp.repeat(balls, 2)
    near_mouth = jax.vmap(lambda r: in_mouth_region(k, r))(s.r[owner])
    valid_jaw = (
        moving[owner] & near_mouth & jnp.repeat(k.drop_on[jaw_ids[:, 0] // 2] & keep_ball, 2)
    )
    rel = lambda x: (x[None] - x[balls][:, None]).reshape(-1, 2)  # noqa: E731
    p0 = jnp.concatenate([rel(s.r), s.r[owner] - jaw_pts])
    p1 = jnp.concatenate([rel(s.v), s.v[owner]])
    p2 = jnp.concatenate([0.5 * rel(a_v), 0.5 * a_v[owner]])
    m = 2 * N_BALLS
    dist = jnp.concatenate([jnp.full(m, 2.0 * k.R), k.R + k.jaw_r[jaw_ids.reshape(-1)]])
    t_both = jnp.minimum(s.t_trans[None], s.t_trans[balls][:, None]).reshape(-1)
    horizon = jnp.concatenate([t_both, s.t_trans[owner]]) - s.t
    valid = jnp.concatenate([valid_pair, valid_jaw])
    possible, t_lb = _chord_screen(p0, p1, p2, dist, horizon)
    possible = possible & valid & (horizon > 0)
    # A candidate whose bound has come due (``force``) is solved now, whatever the others' bounds:
    # among equal bounds it might lose again and again.
    pick = _smallest(jnp.where(possible, jnp.where(force, -1.0, t_lb), INF), EXACT_CONTACTS)
    exact = (p0[pick], p1[pick], p2[pick], dist[pick], horizon[pick])
    return Candidates(possible, t_lb, pick, exact, possible[pick])


def solve_contacts(exact):
    """The exact contact times of ``Candidates.exact`` (``EXACT_CONTACTS`` of them)."""
    return quartic_first_contact(*exact, TOUCH_TOL)


def contact_times(c: Candidates, t_exact):
    """The contact delays from the candidates and their exact times ``t_exact``."""
    possible, t_lb, pick = c.possible, c.t_lb, c.pick
    m = 2 * N_BALLS
    chosen = jnp.zeros(possible.shape, bool).at[pick].set(possible[pick])
    t = jnp.where(possible, t_lb, INF).at[pick].set(jnp.where(possible[pick], t_exact, INF))
    bound = possible & ~chosen
    return t[:m].reshape(2, -1), bound[:m].reshape(2, -1), t[m:].reshape(2, 2), (
        bound[m:].reshape(2, 2)
    )


class Refresh(NamedTuple):
    """What ``refresh_begin`` leaves to ``refresh_end``."""

    a_v: jax.Array
    pidx: jax.Array
    keep_pair: jax.Array
    keep_ball: jax.Array
    contacts: Candidates


def refresh(k: Consts, s: State, balls, force_pair=-1, force_jaws=False, going=True) -> State:
    """Re-solve every event of ``balls`` (indices (2,)): mode change, walls, their pairs.

    ``force_pair`` (a pair index) or ``force_jaws`` (the jaws of ``balls[0]``): a lower bound that
    has come due, to be solved exactly in this refresh. ``going`` false: nothing is written (a
    shot that is over; cheaper in a batch than selecting the old state afterwards).

    In two halves around the exact contact solves (``refresh_begin``, ``solve_contacts``,
    ``refresh_end``), so that a batch solves only the contacts it uses
    (``physics.sim.queue.step_batch``)."""
    s, r = refresh_begin(k, s, balls, force_pair, force_jaws, going)
    return refresh_end(k, s, balls, r, solve_contacts(r.contacts.exact), going)


def refresh_begin(k: Consts, s: State, balls, force_pair=-1, force_jaws=False, going=True):
    """``refresh`` up to the exact contact solves: the state with its new mode-change times, and
    the ``Refresh`` for ``refresh_end``."""
    a_v, _ = accelerations(k, s.v, s.u, s.mode)
    t_trans = s.t_trans.at[jnp.where(going, balls, N_BALLS)].set(
        s.t + transition_delay(k, s.v[balls], s.u[balls], s.mode[balls]), mode="drop"
    )
    s = s._replace(t_trans=t_trans)
    # Each candidate once: a single-ball event names its ball twice, and a pair event's pair is
    # among the pairs of both its balls. Duplicates would waste exact solves and make the scatter
    # below pick between differing copies.
    pidx = jnp.asarray(PAIR_INDEX)[balls].reshape(-1)  # (32,): ball m with ball y; -1: itself
    dup = balls[0] == balls[1]
    others = jnp.arange(N_BALLS)
    keep_pair = jnp.concatenate(
        [others != balls[0], (others != balls[1]) & (others != balls[0]) & ~dup]
    )
    keep_ball = jnp.stack([jnp.array(True), ~dup])
    force = jnp.concatenate([(pidx == force_pair) & keep_pair,
                             jnp.stack([force_jaws, force_jaws]), jnp.zeros(2, bool)])
    contacts = contact_candidates(k, s, a_v, balls, keep_pair, keep_ball, force)
    return s, Refresh(a_v, pidx, keep_pair, keep_ball, contacts)


def refresh_end(k: Consts, s: State, balls, r: Refresh, t_exact, going=True) -> State:
    """``refresh`` from ``refresh_begin``'s state and ``Refresh`` and the exact contact times
    ``t_exact`` of ``r.contacts`` (those not ``r.contacts.solve`` are not read)."""
    a_v, pidx, keep_pair, keep_ball = r.a_v, r.pidx, r.keep_pair, r.keep_ball
    t_pairs, bound_pairs, t_jaws, bound_jaws = contact_times(r.contacts, t_exact)
    t_pairs, bound_pairs = t_pairs.reshape(-1), bound_pairs.reshape(-1)
    horizon = s.t_trans[balls] - s.t
    delay, code, wall_bound = jax.vmap(
        lambda r, v, a, m, h, tj, bj: wall_event(k, r, v, a, m, h, tj, bj)
    )(s.r[balls], s.v[balls], a_v[balls], s.mode[balls], horizon, t_jaws, bound_jaws)
    prow = jnp.where(keep_pair & going, pidx, len(PAIR_I))  # out of range: dropped
    brow = jnp.where(keep_ball & going, balls, N_BALLS)
    return s._replace(
        t_wall=s.t_wall.at[brow].set(s.t + delay, mode="drop"),
        wall_kind=s.wall_kind.at[brow].set(code, mode="drop"),
        wall_bound=s.wall_bound.at[brow].set(wall_bound, mode="drop"),
        t_pair=s.t_pair.at[prow].set(s.t + t_pairs, mode="drop"),
        pair_bound=s.pair_bound.at[prow].set(bound_pairs, mode="drop"),
    )


def next_event(s: State):
    """``(time, kind, index)`` of the earliest pending event."""
    cands = jnp.stack([jnp.min(s.t_trans), jnp.min(s.t_wall), jnp.min(s.t_pair)])
    kind = argmin(cands)
    index = jnp.stack([argmin(s.t_trans), argmin(s.t_wall), argmin(s.t_pair)])[kind]
    return cands[kind], kind, index


