"""``physics.simulate``: every candidate shot of a table in one jit-compiled batch.

Shapes never force a recompile: the table is always padded to 16 balls (NaN rows are absent
balls); a batch goes into a work queue of a fixed capacity (``QUEUES``: a small one for a few
shots, a large one for the rest), simulated a fixed number of lanes at a time, a lane taking the
next queued shot as soon as its own is at rest (``physics.sim.run_queue``). On the CPU a large
batch runs as one such queue per core, all in one compiled program (``split_devices``). The shot
count is a traced value, so any batch up to a capacity runs on the same compiled code, and so do
new parameters. Paths (``paths=True``, for a few shots) run in lockstep chunks of ``PATH_CHUNK``."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import cache, partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh
from jax.sharding import PartitionSpec as P

from physics import compiled, sim
from physics.errors import BadInput
from physics.params import Params

QUEUES = ((64, 16), (8192, 48))  # (capacity, lanes) of the compiled work queues
TABLES = 8  # table states one batch may start from: a fixed stack, so one program serves all
# On the CPU a batch of at least SPLIT_MIN shots runs as one queue per core (a device each, see
# physics.jaxconfig), all in one compiled program; POOLBOT_SIM_DEVICES=1 turns this off.
SPLIT_MIN = QUEUES[0][0] + 1  # every batch too big for the small queue: two programs in all
PATH_CHUNK = 8  # shots per compiled lockstep batch when paths are recorded
MAX_EVENTS = 4000  # guard on events per shot; a break of 16 balls takes a few hundred
PATH_SECONDS = 40.0  # longest path recorded with paths=True, s


@dataclass(frozen=True)
class SimResult:
    """Outcome of N shots (numpy arrays)."""

    final: np.ndarray  # (N, 16, 2) resting centres, NaN where pocketed or absent
    pocket: np.ndarray  # (N, 16) pocket 0-5, -1 where not pocketed
    first_contact: np.ndarray  # (N,) ball first touched by the cue ball, -1 for none
    cushion_after_contact: np.ndarray  # (N,) bool: a ball hit a cushion after the first contact
    rest_time: np.ndarray  # (N,) s until every ball is at rest
    events: np.ndarray  # (N,) number of events simulated
    truncated: np.ndarray  # (N,) bool: stopped by the event guard before rest
    paths: np.ndarray | None = None  # (N, T, 16, 2) centres every time_step, when asked
    dt: float = 0.01

    def __len__(self) -> int:
        return len(self.first_contact)


@cache
def _compiled_paths(max_events: int):
    def one(k, balls, angle, speed, sample_times):
        s = sim.initial_state(k, balls, angle, speed)
        s, paths = sim.run(k, s, max_events, sample_times)
        final = jnp.where((s.mode != sim.GONE)[:, None], s.r, jnp.nan)
        outcome = sim.Outcome(
            final, s.pocket, s.first_contact, s.cushion_after, s.rest_time, s.events, s.truncated
        )
        return outcome, paths

    return compiled.jit(jax.vmap(one, in_axes=(None, None, 0, 0, None)), "paths", max_events)


@cache
def _compiled_queue(lanes: int, max_events: int):
    """A work queue of ``lanes`` lanes: (k, tables (TABLES, 16, 2), table_of, angles, speeds, n)."""
    return compiled.jit(partial(sim.run_queue, lanes=lanes, max_events=max_events), "queue",
                        lanes, max_events)


@cache
def _compiled_split(devices: int, lanes: int, max_events: int):
    """One queue per device (CPU cores as devices), compiled once: rows of (devices, capacity)."""
    def local(k, tables, table_of, angles, speeds, n):
        out = sim.run_queue(k, tables, table_of[0], angles[0], speeds[0], n[0], lanes=lanes,
                            max_events=max_events)
        return jax.tree.map(lambda x: x[None], out)

    mesh = Mesh(np.array(jax.devices()[:devices]), ("d",))
    split = jax.shard_map(local, mesh=mesh, in_specs=(P(), P(), P("d"), P("d"), P("d"), P("d")),
                          out_specs=P("d"), check_vma=False)  # fmt: skip
    return compiled.jit(split, "split", devices, lanes, max_events)


def split_devices() -> int:
    """Devices a large batch is split over: every CPU device (one per core, see physics.jaxconfig),
    or POOLBOT_SIM_DEVICES (1: never split)."""
    devices = jax.devices()
    want = os.environ.get("POOLBOT_SIM_DEVICES", "")
    n = int(want) if want.strip().isdigit() else (len(devices) if devices[0].platform == "cpu"
                                                   else 1)  # fmt: skip
    return max(1, min(n, len(devices)))


def _check(balls, angles, speeds, table_of):
    balls = np.asarray(balls, np.float64)
    if balls.shape == (16, 2):
        balls = balls[None]
    elif table_of is None or balls.ndim != 3 or balls.shape[1:] != (16, 2) \
            or not 1 <= len(balls) <= TABLES:  # fmt: skip
        raise BadInput(
            f"balls must have shape (16, 2), or (T <= {TABLES}, 16, 2) with table_of, "
            f"got {balls.shape}",
            hint="pad to 16 balls with NaN rows for absent ones",
        )
    if np.isnan(balls[:, 0]).any():
        raise BadInput("no cue ball (ball 0) on the table", hint="place the cue ball")
    angles = np.atleast_1d(np.asarray(angles, np.float64))
    speeds = np.atleast_1d(np.asarray(speeds, np.float64))
    if speeds.shape == (1,) and angles.shape[0] > 1:
        speeds = np.full_like(angles, speeds[0])
    if angles.shape != speeds.shape or angles.ndim != 1:
        raise BadInput(
            f"angles {angles.shape} and speeds {speeds.shape} must be (N,) each",
            hint="one angle and one speed per shot",
        )
    if not (np.isfinite(angles).all() and np.isfinite(speeds).all()) or (speeds < 0).any():
        raise BadInput("angles and speeds must be finite, speeds >= 0", hint="check the shot")
    if table_of is None:
        table_of = np.zeros(len(angles), np.int64)
    table_of = np.asarray(table_of)
    indices = np.issubdtype(table_of.dtype, np.integer) and table_of.shape == angles.shape
    if not indices or (len(table_of) and not 0 <= table_of.min() <= table_of.max() < len(balls)):
        raise BadInput(
            f"table_of must be (N,) indices into the {len(balls)} table states",
            hint="one table index per shot",
        )
    return balls, angles, speeds, table_of.astype(np.int32)


def _queues(n: int):
    """(start, count, capacity, lanes) of the queues covering n shots."""
    big = QUEUES[-1][0]
    out = []
    for start in range(0, n, big):
        count = min(big, n - start)
        cap, lanes = next((c, w) for c, w in QUEUES if c >= count)
        out.append((start, count, cap, lanes))
    return out


def _padded(size, *arrays):
    """Each array to ``size`` entries, its last one repeated."""
    return [np.concatenate([a, np.repeat(a[-1:], size - len(a))]) if size > len(a) else a
            for a in arrays]  # fmt: skip


def simulate(
    balls,
    angles,
    speeds,
    params: Params | None = None,
    paths: bool = False,
    max_events: int = MAX_EVENTS,
    table_of=None,
) -> SimResult:
    """Simulate N centre-struck shots, all in one batch.

    balls: (16, 2) centres in m, NaN rows for absent balls; or a stack of up to ``TABLES``
    table states (T, 16, 2) with ``table_of`` (N,) the one each shot starts from (the planner's
    noisy samples over several observed-table variants are one batch). angles, speeds: (N,) the
    cue ball's launch direction (rad, counter-clockwise from +x) and speed (m/s). With
    ``paths=True`` (one table state) the result also holds every ball's centre every
    ``params.physics.time_step`` (use for a few shots).
    """
    params = params or Params()
    tables, angles, speeds, table_of = _check(balls, angles, speeds, table_of)
    k = _consts(params)
    dt = params.physics.time_step
    if paths:
        if len(tables) > 1:
            raise BadInput("paths are recorded from one table state", hint="one call per table")
        n_samples = int(math.ceil(PATH_SECONDS / dt)) + 1
        sample_times = np.arange(n_samples) * dt
        fn = _compiled_paths(max_events)
        pending = []
        for start in range(0, len(angles), PATH_CHUNK):
            stop = start + PATH_CHUNK
            a, v = _padded(PATH_CHUNK, angles[start:stop], speeds[start:stop])
            pending.append(fn(k, tables[0], a, v, sample_times))
        outs = [jax.device_get(o) for o, _ in pending]
        path_arr = np.concatenate([jax.device_get(p) for _, p in pending])[: len(angles)]
        return _result(_joined(outs, len(angles)), path_arr, dt)
    stack = np.concatenate([tables, np.repeat(tables[:1], TABLES - len(tables), axis=0)])
    devices = split_devices()
    if devices > 1 and SPLIT_MIN <= len(angles) <= devices * QUEUES[-1][0]:
        # Shot i on device i % devices: every device gets a like share of soft and hard shots.
        cap, lanes = QUEUES[-1]
        parts = [_padded(cap, table_of[d::devices], angles[d::devices], speeds[d::devices])
                 for d in range(devices)]  # fmt: skip
        counts = np.array([len(angles[d::devices]) for d in range(devices)])
        fn = _compiled_split(devices, lanes, max_events)
        out = jax.device_get(fn(k, stack, *(np.stack(col) for col in zip(*parts, strict=True)),
                                counts))  # fmt: skip
        cat = []
        for x in out:
            x = np.asarray(x)
            whole = np.empty((len(angles),) + x.shape[2:], x.dtype)
            for d in range(devices):
                whole[d::devices] = x[d, : counts[d]]
            cat.append(whole)
        return _result(cat, None, dt)
    pending = []
    for start, count, cap, lanes in _queues(len(angles)):
        t, a, v = _padded(cap, *(x[start : start + count] for x in (table_of, angles, speeds)))
        pending.append(_compiled_queue(lanes, max_events)(k, stack, t, a, v, count))
    return _result(_joined([jax.device_get(o) for o in pending], len(angles)), None, dt)


def _joined(outs, n: int) -> list:
    """The outcome fields of consecutive batches ``outs``, joined, their first ``n`` shots."""
    return [np.concatenate([np.asarray(o[i]) for o in outs])[:n] for i in range(7)]


def _result(cat, path_arr, dt) -> SimResult:
    return SimResult(
        final=cat[0], pocket=cat[1].astype(np.int64), first_contact=cat[2].astype(np.int64),
        cushion_after_contact=cat[3].astype(bool), rest_time=cat[4], events=cat[5],
        truncated=cat[6].astype(bool), paths=path_arr, dt=dt,
    )  # fmt: skip


_CONSTS_CACHE: dict = {}


def _consts(params: Params):
    key = (params.table, params.ball, params.physics)
    if key not in _CONSTS_CACHE:
        _CONSTS_CACHE.clear()
        _CONSTS_CACHE[key] = sim.make_consts(params)
    return _CONSTS_CACHE[key]

