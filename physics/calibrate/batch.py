"""Shots on many tables under many parameter sets, all in one compiled call.

``physics.simulate`` runs N shots of one table under one ``Params``; a fit needs every record's
shots (many tables) under several candidate constants at once. :func:`simulate_many` takes a
list of items — (table, parameter set, angle, speed) — and runs them as one work queue (a block
of at most 128 tables × 16 parameter sets a call, more in several): a fixed
number of lanes, each lane taking the next queued item as soon as its shot is at rest, with the
item's own table and its own simulator constants (``physics.sim.Consts``, stacked). On the CPU
the items are dealt over the cores (one queue per core, one program), like the simulator's.

Shapes are padded to one size each (:data:`ITEM_BUCKETS`, :data:`TABLE_BUCKETS`,
:data:`PARAM_BUCKETS`; a larger batch is chunked), so a fit uses one program: compiled once and
kept on disk (``physics.compiled``), a later fit loads it instead of tracing and compiling (the
compile is most of a cold fit: about 40 s on the 2-core CPU). The queue steps each shot with the
kernel's own step (``physics.sim.step``: one event an iteration, each lane carrying its next
event, a finished shot writing nothing), like the simulator's queue.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from physics.params import Params

ITEM_BUCKETS = (4096,)  # queue capacity per core (a larger batch is chunked)
TABLE_BUCKETS = (128,)  # tables a batch (Problem.run chunks the records by this)
PARAM_BUCKETS = (16,)  # parameter sets a batch
LANES = 48  # shots simulated at a time per core
REFILL_EVERY = 4  # events between refills of finished lanes
MAX_EVENTS = 4000  # the simulator's guard on events per shot


@dataclass(frozen=True)
class Outcomes:
    """Outcome of each item (numpy): resting centres (NaN: pocketed or absent), pockets (−1:
    not pocketed) and the first ball the cue ball touched (−1: none)."""

    final: np.ndarray  # (M, 16, 2)
    pocket: np.ndarray  # (M, 16)
    first_contact: np.ndarray  # (M,)


def _bucket(n: int, buckets) -> int:
    return next((b for b in buckets if b >= n), buckets[-1])


def _source_key() -> str:
    """A hash of this module's source: the kept program is traced from it (and the kernel,
    which ``physics.compiled`` fingerprints itself)."""
    import hashlib
    from pathlib import Path

    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]


@cache
def _compiled(devices: int, lanes: int, max_events: int):
    import jax
    import jax.numpy as jnp
    from jax import lax
    from jax.sharding import Mesh
    from jax.sharding import PartitionSpec as P

    from physics import compiled
    from physics.sim import GONE, initial_state, next_event, pending, step

    def queue(K, tables, tidx, pidx, angles, speeds, n):
        q = angles.shape[0]
        gather = lambda i: jax.tree.map(lambda x: x[i], K)  # noqa: E731
        init = jax.vmap(initial_state)
        steps = jax.vmap(lambda k, s, nxt: step(k, s, nxt, max_events))
        nexts = jax.vmap(next_event)
        going = jax.vmap(lambda k, s, t: pending(k, s, t, max_events))
        fills = max(1, lanes // REFILL_EVERY)

        def write(out, shot, s, mask):
            row = jnp.where(mask, shot, q)  # row q: a dump for lanes with nothing to write
            final = jnp.where((s.mode != GONE)[..., None], s.r, jnp.nan)
            vals = (final, s.pocket, s.first_contact)
            return tuple(o.at[row].set(x, mode="drop") for o, x in zip(out, vals, strict=True))

        def refill(inner):
            s, kl, nxt, shot, ptr, out = inner
            done = (shot < 0) | ~going(kl, s, nxt[0])
            out = write(out, shot, s, done & (shot >= 0))
            rank = jnp.cumsum(done) - 1
            take = done & (ptr + rank < n) & (rank < fills)
            slots = jnp.nonzero(take, size=fills, fill_value=lanes)[0]
            ids = ptr + jnp.arange(fills)
            safe = jnp.clip(ids, 0, q - 1)
            kf = gather(pidx[safe])
            fresh = init(kf, tables[tidx[safe]], angles[safe], speeds[safe])
            put = lambda o, f: o.at[slots].set(f, mode="drop")  # noqa: E731
            s = jax.tree.map(put, s, fresh)
            kl = jax.tree.map(put, kl, kf)
            nxt = jax.tree.map(put, nxt, nexts(fresh))
            shot = jnp.where(done, -1, shot).at[slots].set(ids, mode="drop")
            return s, kl, nxt, shot, ptr + jnp.sum(take), out

        def cond(carry):
            _, (s, kl, nxt, shot, ptr, _) = carry
            return (ptr < n) | jnp.any((shot >= 0) & going(kl, s, nxt[0]))

        def body(carry):
            it, inner = carry
            s, kl, nxt, shot, _, _ = inner
            free = jnp.any((shot < 0) | ~going(kl, s, nxt[0]))
            inner = lax.cond((it % REFILL_EVERY == 0) & free, refill, lambda c: c, inner)
            s, kl, nxt, shot, ptr, out = inner
            s, nxt = steps(kl, s, nxt)
            return it + 1, (s, kl, nxt, shot, ptr, out)

        zero = jnp.zeros(lanes, int)
        k0 = gather(zero)
        s0 = init(k0, tables[zero], jnp.zeros(lanes), jnp.zeros(lanes))
        out0 = (jnp.full((q, 16, 2), jnp.nan), jnp.full((q, 16), -1), jnp.full((q,), -1))
        carry = (jnp.zeros((), int), (s0, k0, nexts(s0), jnp.full((lanes,), -1),
                                      jnp.zeros((), int), out0))  # fmt: skip
        _, (s, kl, _, shot, _, out) = lax.while_loop(cond, body, carry)
        return write(out, shot, s, shot >= 0)

    key = ("calibrate", devices, lanes, max_events, REFILL_EVERY, _source_key())
    if devices == 1:
        return compiled.jit(lambda *a: jax.tree.map(lambda x: x[None], queue(
            a[0], a[1], a[2][0], a[3][0], a[4][0], a[5][0], a[6][0])), *key)  # fmt: skip

    def local(K, tables, tidx, pidx, angles, speeds, n):
        out = queue(K, tables, tidx[0], pidx[0], angles[0], speeds[0], n[0])
        return jax.tree.map(lambda x: x[None], out)

    mesh = Mesh(np.array(jax.devices()[:devices]), ("d",))
    row = P("d")
    split = jax.shard_map(local, mesh=mesh, in_specs=(P(), P(), row, row, row, row, row),
                          out_specs=row, check_vma=False)  # fmt: skip
    return compiled.jit(split, *key)


def _stacked(params_list: list[Params], size: int):
    import jax
    import jax.numpy as jnp

    from physics.simulator import _consts

    consts = [_consts(p) for p in params_list]
    models = {c.model for c in consts}
    if len(models) > 1:
        raise ValueError(f"one batch needs one collision model, got {sorted(models)}")
    consts += [consts[-1]] * (size - len(consts))
    return jax.tree.map(lambda *xs: jnp.stack(xs), *consts)


def simulate_many(tables, params_list: list[Params], table_of, params_of, angles,
                  speeds) -> Outcomes:  # fmt: skip
    """Item ``m``: shot ``angles[m], speeds[m]`` on table ``tables[table_of[m]]`` ((T, 16, 2),
    NaN rows absent) under ``params_list[params_of[m]]`` (all of one collision model)."""
    import jax

    from physics.simulator import split_devices

    tables = np.asarray(tables, float)
    table_of = np.asarray(table_of, int)
    params_of = np.asarray(params_of, int)
    angles = np.asarray(angles, float)
    speeds = np.maximum(np.asarray(speeds, float), 0.0)
    m = len(angles)
    final = np.full((m, 16, 2), np.nan)
    pocket = np.full((m, 16), -1, np.int64)
    first = np.full(m, -1, np.int64)
    if m == 0:
        return Outcomes(final, pocket, first)
    if len(tables) > TABLE_BUCKETS[-1] or len(params_list) > PARAM_BUCKETS[-1]:
        # More tables or parameter sets than one program takes: a call per block of them.
        tb, pb = TABLE_BUCKETS[-1], PARAM_BUCKETS[-1]
        for t0 in range(0, len(tables), tb):
            for p0 in range(0, len(params_list), pb):
                sel = np.flatnonzero((table_of >= t0) & (table_of < t0 + tb) &
                                     (params_of >= p0) & (params_of < p0 + pb))  # fmt: skip
                if not len(sel):
                    continue
                sub = simulate_many(tables[t0 : t0 + tb], params_list[p0 : p0 + pb],
                                    table_of[sel] - t0, params_of[sel] - p0, angles[sel],
                                    speeds[sel])  # fmt: skip
                final[sel], pocket[sel], first[sel] = sub.final, sub.pocket, sub.first_contact
        return Outcomes(final, pocket, first)
    devices = split_devices()
    t_size = _bucket(len(tables), TABLE_BUCKETS)
    p_size = _bucket(len(params_list), PARAM_BUCKETS)
    padded = np.concatenate([tables, np.repeat(tables[:1], t_size - len(tables), 0)])
    K = _stacked(params_list, p_size)
    fn = _compiled(devices, LANES, MAX_EVENTS)
    per_call = devices * ITEM_BUCKETS[-1]
    # Slow shots first: the queue ends with short ones, so no lane idles on one long shot.
    order = np.argsort(-speeds, kind="stable")
    for start in range(0, m, per_call):
        idx = order[start : start + per_call]
        parts = [idx[d::devices] for d in range(devices)]
        counts = np.array([len(p) for p in parts])
        cap = _bucket(int(counts.max()), ITEM_BUCKETS)

        def column(values, fill, parts=parts, cap=cap):
            out = np.full((devices, cap), fill, values.dtype)
            for d, p in enumerate(parts):
                out[d, : len(p)] = values[p]
            return out

        res = jax.device_get(fn(K, padded, column(table_of, 0), column(params_of, 0),
                                column(angles, 0.0), column(speeds, 0.0), counts))  # fmt: skip
        for d, p in enumerate(parts):
            final[p] = res[0][d, : len(p)]
            pocket[p] = res[1][d, : len(p)]
            first[p] = res[2][d, : len(p)]
    return Outcomes(final, pocket, first)
