"""The run loop: a shot from its start to rest, event by event (``run``, optionally sampling
the centres), and the work queue that simulates a batch of shots on a fixed number of lanes
(``run_queue``). Written for one shot; batching is ``vmap`` inside the queue, and each queued shot
names the table state it starts from (one of a stack), so that the noisy samples over several
table states are one batch.

One iteration finds the earliest event of the shot (``events.next_event``), advances every ball
to it analytically (``motion.advance``) and applies it (``apply.apply_event``). The work queue
steps its lanes with ``step_batch``: the same numbers, with the two costliest parts of an
event, the cushion response and the exact contact solves, computed only on the lanes that use
them (``compacted``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from physics.roots import INF
from physics.sim.apply import apply_begin, apply_event, cushion_inputs
from physics.sim.collisions import MODELS
from physics.sim.events import next_event, refresh, refresh_end, solve_contacts
from physics.sim.motion import advance, mode_of, positions_at
from physics.sim.state import GONE, N_BALLS, PAIR_I, Consts, State


def initial_state(k: Consts, balls, angle, speed) -> State:
    """A shot: the cue ball (0) launched centre-struck (``u = v``: no spin) at ``speed``."""
    present = ~jnp.isnan(balls[:, 0])
    r = jnp.where(present[:, None], balls, 0.0)
    v = jnp.zeros((N_BALLS, 2)).at[0].set(speed * jnp.stack([jnp.cos(angle), jnp.sin(angle)]))
    v = jnp.where(present[:, None], v, 0.0)
    u = v
    mode = mode_of(v, u, present)
    s = State(
        t=jnp.zeros(()), r=r, v=v, u=u, w_z=jnp.zeros((N_BALLS,)), mode=mode,
        t_trans=jnp.full((N_BALLS,), INF), t_wall=jnp.full((N_BALLS,), INF),
        wall_kind=jnp.zeros((N_BALLS,), int), t_pair=jnp.full((len(PAIR_I),), INF),
        last_hit=jnp.full((N_BALLS,), -INF), pair_bound=jnp.zeros((len(PAIR_I),), bool),
        wall_bound=jnp.zeros((N_BALLS,), bool),
        pocket=jnp.full((N_BALLS,), -1, int), first_contact=jnp.array(-1, int),
        cushion_after=jnp.array(False), rest_time=jnp.zeros(()), events=jnp.zeros((), int),
        truncated=jnp.array(False),
    )  # fmt: skip
    # Only the cue ball moves: its events are every event there is.
    return refresh(k, s, jnp.array([0, 0]))



def run(k: Consts, s: State, max_events: int, sample_times=None):
    """Events until rest (or ``max_events``). With ``sample_times`` (T,), also the centres then."""
    record = sample_times is not None

    def cond(carry):
        return _still_running(k, carry[0], max_events)

    def body(carry):
        s, paths = carry
        t_next, kind, index = next_event(s)
        if record:
            tau = sample_times - s.t
            take = (tau >= 0) & (sample_times < t_next)
            pos = positions_at(k, s, tau)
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


def pending(k: Consts, s: State, t_next, max_events: int):
    """Whether a shot whose next event is at ``t_next`` goes on (not at rest, nor guarded)."""
    return jnp.isfinite(t_next) & (s.events < max_events) & (t_next <= k.max_time)


def _still_running(k: Consts, s: State, max_events: int):
    return pending(k, s, next_event(s)[0], max_events)


def step(k: Consts, s: State, nxt, max_events: int):
    """One event of one shot whose next event ``nxt = next_event(s)`` is known, or nothing
    when the shot is over: the new state and its own next event (a work queue carries it, so
    each lane finds its next event once an iteration; ``physics.calibrate.batch`` too).

    A shot that is over advances by 0 (exactly the same state) and its event writes nothing
    (``apply_event``'s ``going``): cheaper in a batch than selecting the old state afterwards."""
    t_next, kind, index = nxt
    going = pending(k, s, t_next, max_events)
    s2 = apply_event(k, advance(k, s, jnp.where(going, t_next, s.t)), kind, index, going)
    s2 = s2._replace(rest_time=jnp.where(going, t_next, s.rest_time))
    return s2, next_event(s2)


# Lanes given the cushion response at a time, per 48 lanes (in proportion to a queue's lanes, at
# least 4): a fifth of the events are wall events, so 48 lanes hold more than 16 of them in about
# 1 % of the steps (those take a second round).
CUSHION_SLOTS = 16
# Exact contact solves at a time, per 48 lanes (in proportion, at least 8): a lane picks two, under
# a third of them possible (28 of 96 on average on the bench's 16-ball shots; more than 40 in ~2 %
# of the steps), the others not solved.
CONTACT_SLOTS = 40


def compacted(fn, used, args, slots: int):
    """``fn`` (batched over the leading axis) of ``args``, computed only on the lanes where
    ``used``: ``slots`` of them at a time (gathered, ``fn`` on those, the results put back),
    as many times as it takes (once but in a few steps in a hundred); other lanes get zeros.
    One copy of ``fn`` in the program, so its compile is paid once."""
    n = used.shape[0]
    rank = jnp.cumsum(used) - 1  # among the lanes used
    shapes = jax.eval_shape(fn, *jax.tree.map(lambda x: x[:slots], args))
    out0 = jax.tree.map(lambda o: jnp.zeros((n,) + o.shape[1:], o.dtype), shapes)

    def chunk(carry):
        first, out = carry
        take = used & (rank >= first) & (rank < first + slots)
        # Unused slots name no lane (row n: its gather is clamped, its result dropped), so no
        # lane is written twice, by copies that might differ in their last bits.
        rows = jnp.nonzero(take, size=slots, fill_value=n)[0]
        res = fn(*jax.tree.map(lambda x: x[jnp.minimum(rows, n - 1)], args))
        out = jax.tree.map(lambda o, r: o.at[rows].set(r, mode="drop"), out, res)
        return first + slots, out

    _, out = lax.while_loop(lambda c: c[0] < jnp.sum(used), chunk, (jnp.zeros((), int), out0))
    return out


def step_batch(k: Consts, s: State, nxt, max_events: int, slots: int = CUSHION_SLOTS):
    """``step`` of a batch of shots (every array with a leading lane axis, ``k`` shared), the
    same numbers: the cushion response (the realistic one is a fifth of a step) is computed on
    the lanes whose event is a bounce only (``compacted``)."""
    t_next, kind, index = nxt
    going = jax.vmap(lambda s, t: pending(k, s, t, max_events))(s, t_next)
    s = jax.vmap(lambda s, t: advance(k, s, t))(s, jnp.where(going, t_next, s.t))
    args, used = jax.vmap(lambda s, kd, i: cushion_inputs(k, s, kd, i))(s, kind, index)
    lanes = going.shape[0]
    response = compacted(jax.vmap(lambda v, w, n, r: MODELS[k.model].ball_cushion(k, v, w, n, r)),
                         used & going, args, max(4, slots * lanes // 48))  # fmt: skip

    s, pair, r = jax.vmap(lambda s, kd, i, g, resp: apply_begin(k, s, kd, i, g, resp))(
        s, kind, index, going, response
    )
    # The exact contact solves the lanes use (under a third of them): two per lane.
    lanes, n = r.contacts.solve.shape
    flat = jax.tree.map(lambda x: x.reshape((lanes * n,) + x.shape[2:]), r.contacts.exact)
    used = (r.contacts.solve & going[:, None]).reshape(-1)
    solve = jax.vmap(lambda *a: solve_contacts(a))
    t_exact = compacted(solve, used, flat, max(8, CONTACT_SLOTS * lanes // 48)).reshape(lanes, n)

    def finish(s, pair, r, t_ex, g, t):
        s2 = refresh_end(k, s, pair, r, t_ex, g)
        return s2._replace(rest_time=jnp.where(g, t, s2.rest_time))

    s2 = jax.vmap(finish)(s, pair, r, t_exact, going, t_next)
    return s2, jax.vmap(next_event)(s2)


class Outcome(NamedTuple):
    final: jax.Array  # (Q, 16, 2)
    pocket: jax.Array  # (Q, 16)
    first_contact: jax.Array  # (Q,)
    cushion_after: jax.Array  # (Q,)
    rest_time: jax.Array  # (Q,)
    events: jax.Array  # (Q,)
    truncated: jax.Array  # (Q,)


def run_queue(k: Consts, tables, table_of, angles, speeds, n, lanes: int, max_events: int,
              refill_every: int = 4) -> Outcome:
    """Shots ``0..n-1`` of ``angles, speeds`` ((Q,) each) on ``lanes`` shots at a time, shot
    ``i`` from the table state ``tables[table_of[i]]`` (``tables`` (T, 16, 2), ``table_of`` (Q,)).

    A work queue instead of one lockstep batch: a lane whose shot has come to rest takes the next
    shot of the queue (checked every ``refill_every`` events), so a long break does not keep
    every finished lane idle. Results are identical to simulating each shot alone.
    """
    q = angles.shape[0]
    # Each lane carries its next event (``next_event``), found once per iteration, at the end of
    # its step: the loop's test, the refill and the next step read it.
    step_all = lambda s, nxt: step_batch(k, s, nxt, max_events)  # noqa: E731
    init = jax.vmap(lambda t, a, v: initial_state(k, tables[t], a, v))
    nexts = jax.vmap(next_event)
    going = jax.vmap(lambda s, t: pending(k, s, t, max_events))

    def write(out: Outcome, shot, s: State, t_next, mask) -> Outcome:
        row = jnp.where(mask, shot, q)  # row q is a dump for lanes with nothing to write
        final = jnp.where((s.mode != GONE)[..., None], s.r, jnp.nan)
        # Stopped by the guard: events still pending, but too many or too late.
        vals = Outcome(final, s.pocket, s.first_contact, s.cushion_after, s.rest_time,
                       s.events, jnp.isfinite(t_next))
        return jax.tree.map(lambda o, x: o.at[row].set(x, mode="drop"), out, vals)

    fills = max(1, lanes // refill_every)  # fresh states made per refill, at most

    def refill(carry):
        s, nxt, shot, ptr, out = carry
        done = (shot < 0) | ~going(s, nxt[0])
        out = write(out, shot, s, nxt[0], done & (shot >= 0))
        rank = jnp.cumsum(done) - 1  # among the free lanes
        take = done & (ptr + rank < n) & (rank < fills)
        # The k-th lane taken gets shot ptr + k; only those lanes get a fresh state computed.
        slots = jnp.nonzero(take, size=fills, fill_value=lanes)[0]
        ids = ptr + jnp.arange(fills)
        at = jnp.clip(ids, 0, q - 1)
        fresh = init(table_of[at], angles[at], speeds[at])
        put = lambda o, f: o.at[slots].set(f, mode="drop")  # noqa: E731
        s = jax.tree.map(put, s, fresh)
        nxt = jax.tree.map(put, nxt, nexts(fresh))
        shot = jnp.where(done, -1, shot).at[slots].set(ids, mode="drop")
        return s, nxt, shot, ptr + jnp.sum(take), out

    def cond(carry):
        it, (s, nxt, shot, ptr, out) = carry
        return (ptr < n) | jnp.any((shot >= 0) & going(s, nxt[0]))

    def any_done(inner):
        s, nxt, shot, ptr, out = inner
        return jnp.any((shot < 0) | ~going(s, nxt[0]))

    def body(carry):
        it, inner = carry
        # Refill only when a lane is free: fresh states cost as much as an event.
        inner = lax.cond((it % refill_every == 0) & any_done(inner), refill, lambda c: c, inner)
        s, nxt, shot, ptr, out = inner
        s, nxt = step_all(s, nxt)
        return it + 1, (s, nxt, shot, ptr, out)

    s0 = init(jnp.zeros(lanes, int), jnp.zeros(lanes), jnp.zeros(lanes))
    out0 = Outcome(
        final=jnp.full((q, N_BALLS, 2), jnp.nan), pocket=jnp.full((q, N_BALLS), -1),
        first_contact=jnp.full((q,), -1), cushion_after=jnp.zeros((q,), bool),
        rest_time=jnp.zeros((q,)), events=jnp.zeros((q,), int), truncated=jnp.zeros((q,), bool),
    )  # fmt: skip
    carry = (jnp.zeros((), int),
             (s0, nexts(s0), jnp.full((lanes,), -1), jnp.zeros((), int), out0))  # fmt: skip
    _, (s, nxt, shot, _, out) = lax.while_loop(cond, body, carry)
    return write(out, shot, s, nxt[0], shot >= 0)
