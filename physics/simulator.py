"""``physics.simulate``: every candidate shot of a table in one jit-compiled batch.

Shapes never force a recompile: the table is always padded to 16 balls (NaN rows are absent
balls) and the batch is cut into chunks of a few fixed sizes (``CHUNK_SIZES``), the last one padded
by repeating a shot. Parameters are traced values, so a new parameters file does not recompile
either; only ``max_events`` and the path length are compile-time constants.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import cache

import numpy as np

from physics import kernel
from physics.errors import BadInput
from physics.params import Params

CHUNK_SIZES = (8, 64, 256, 1024)  # compiled batch sizes; larger batches run as several chunks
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


def _jax():
    import jax

    return jax


@cache
def _compiled(n: int, n_samples: int, max_events: int):
    jax = _jax()
    import jax.numpy as jnp

    def one(k, balls, angle, speed, sample_times):
        s = kernel.initial_state(k, balls, angle, speed)
        s, paths = kernel.run(k, s, max_events, sample_times if n_samples else None)
        final = jnp.where((s.mode != kernel.GONE)[:, None], s.r, jnp.nan)
        return final, s.pocket, s.first_contact, s.cushion_after, s.rest_time, s.events, \
            s.truncated, paths

    batched = jax.vmap(one, in_axes=(None, None, 0, 0, None))
    return jax.jit(batched)


def _check(balls, angles, speeds):
    balls = np.asarray(balls, np.float64)
    if balls.shape != (16, 2):
        raise BadInput(
            f"balls must have shape (16, 2), got {balls.shape}",
            hint="pad to 16 balls with NaN rows for absent ones",
        )
    if np.isnan(balls[0]).any():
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
    return balls, angles, speeds


def _chunks(n: int):
    """Chunk sizes covering n shots: full largest chunks, then the smallest size that fits."""
    big = CHUNK_SIZES[-1]
    out = [big] * (n // big)
    rest = n - big * len(out)
    if rest:
        out.append(next(c for c in CHUNK_SIZES if c >= rest))
    return out


def simulate(
    balls,
    angles,
    speeds,
    params: Params | None = None,
    paths: bool = False,
    max_events: int = MAX_EVENTS,
) -> SimResult:
    """Simulate N centre-struck shots from one table state, all in one batch.

    balls: (16, 2) centres in m, NaN rows for absent balls. angles, speeds: (N,) the cue ball's
    launch direction (rad, counter-clockwise from +x) and speed (m/s). With ``paths=True`` the
    result also holds every ball's centre every ``params.physics.time_step`` (use for a few shots).
    """
    jax = _jax()
    params = params or Params()
    balls, angles, speeds = _check(balls, angles, speeds)
    k = _consts(params)
    dt = params.physics.time_step
    n_samples = int(math.ceil(PATH_SECONDS / dt)) + 1 if paths else 0
    sample_times = np.arange(n_samples) * dt
    outs = []
    start = 0
    for size in _chunks(len(angles)):
        a = angles[start : start + size]
        v = speeds[start : start + size]
        pad = size - len(a)
        if pad:
            a = np.concatenate([a, np.repeat(a[-1:], pad)])
            v = np.concatenate([v, np.repeat(v[-1:], pad)])
        fn = _compiled(size, n_samples, max_events)
        outs.append((fn(k, balls, a, v, sample_times), size - pad))
        start += size
    parts = [[np.asarray(x)[:keep] for x in jax.device_get(o)] for o, keep in outs]
    cat = [np.concatenate([p[i] for p in parts]) for i in range(8)]
    return SimResult(
        final=cat[0], pocket=cat[1].astype(np.int64), first_contact=cat[2].astype(np.int64),
        cushion_after_contact=cat[3].astype(bool), rest_time=cat[4], events=cat[5],
        truncated=cat[6].astype(bool), paths=cat[7] if paths else None, dt=dt,
    )  # fmt: skip


_CONSTS_CACHE: dict = {}


def _consts(params: Params):
    key = (params.table, params.ball, params.physics)
    if key not in _CONSTS_CACHE:
        _CONSTS_CACHE.clear()
        _CONSTS_CACHE[key] = kernel.make_consts(params)
    return _CONSTS_CACHE[key]


def enable_compilation_cache(path: str | None = None) -> None:
    """Persist compiled kernels across runs (first plan of a new process is then fast)."""
    jax = _jax()
    path = path or os.environ.get(
        "POOLBOT_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "poolbot-jax")
    )
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
