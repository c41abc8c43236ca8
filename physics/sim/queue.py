"""The run loop: a shot from its start to rest, event by event (``run``, optionally sampling
the centres), and the work queue that simulates a batch of shots on a fixed number of lanes
(``run_queue``). Written for one table; batching is ``vmap`` inside the queue.

One iteration finds the earliest event of the shot (``events.next_event``), advances every ball
to it analytically (``motion.advance``) and applies it (``apply.apply_event``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from physics.roots import INF
from physics.sim.apply import apply_event
from physics.sim.events import next_event, refresh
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


def _still_running(k: Consts, s: State, max_events: int):
    t_next, _, _ = next_event(s)
    return jnp.isfinite(t_next) & (s.events < max_events) & (t_next <= k.max_time)


def _step(k: Consts, s: State, max_events: int) -> State:
    """One event of one shot, or nothing when the shot is over.

    A shot that is over advances by 0 (exactly the same state) and its event writes nothing
    (``apply_event``'s ``going``): cheaper in a batch than selecting the old state afterwards."""
    t_next, kind, index = next_event(s)
    going = _still_running(k, s, max_events)
    s2 = apply_event(k, advance(k, s, jnp.where(going, t_next, s.t)), kind, index, going)
    return s2._replace(rest_time=jnp.where(going, t_next, s.rest_time))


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
