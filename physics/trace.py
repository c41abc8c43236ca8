"""One shot event by event: the state after every event, for tests, debugging and drawing.

Slow (one compiled step per event, driven from Python) and exact: it runs the very kernel
functions that ``physics.simulate`` batches, so what it shows is what the batch computes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from physics import sim
from physics.params import Params


@dataclass(frozen=True)
class Event:
    time: float  # s
    kind: str  # "transition", "wall", "pair"
    balls: tuple[int, ...]  # the ball(s) it changed
    wall: int  # wall code (physics.sim.state docstring) for a wall event, else -1
    r: np.ndarray  # (16, 2) centres just after it
    v: np.ndarray  # (16, 2) velocities just after it
    u: np.ndarray  # (16, 2) slip velocities just after it
    w_z: np.ndarray  # (16,) spins about the vertical just after it, rad/s
    mode: np.ndarray  # (16,)
    pocket: np.ndarray  # (16,)


@lru_cache(maxsize=4)
def _step_fn():
    import jax

    def step(k, s):
        t, kind, i = sim.next_event(s)
        s2 = sim.apply_event(k, sim.advance(k, s, t), kind, i)
        return s2, t, kind, i

    return jax.jit(step), jax.jit(sim.initial_state)


def trace(balls, angle: float, speed: float, params: Params | None = None, max_events=2000):
    """Events of one shot until rest: a list of :class:`Event`."""
    import jax.numpy as jnp

    params = params or Params()
    k = sim.make_consts(params)
    step, init = _step_fn()
    s = init(k, jnp.asarray(np.asarray(balls, float)), float(angle), float(speed))
    return _events(s, step, k, max_events)


def _events(s, step, k, max_events):
    out = []
    names = ("transition", "wall", "pair")
    for _ in range(max_events):
        t_next, _, _ = sim.next_event(s)
        if not np.isfinite(float(t_next)):
            break
        wall_kinds = np.asarray(s.wall_kind)
        s, t, kind, i = step(k, s)
        kind, i = int(kind), int(i)
        if kind == sim.KIND_PAIR:
            changed = (int(sim.PAIR_I[i]), int(sim.PAIR_J[i]))
        else:
            changed = (i,)
        out.append(
            Event(
                time=float(t), kind=names[kind], balls=changed,
                wall=int(wall_kinds[i]) if kind == sim.KIND_WALL else -1,
                r=np.asarray(s.r), v=np.asarray(s.v), u=np.asarray(s.u), w_z=np.asarray(s.w_z),
                mode=np.asarray(s.mode), pocket=np.asarray(s.pocket),
            )
        )  # fmt: skip
    return out


def energy(event: Event, params: Params | None = None) -> float:
    """Kinetic energy of the balls on the table, J (translation + rotation about x, y)."""
    params = params or Params()
    m = params.ball.mass
    on = event.mode != sim.GONE
    v2 = (event.v[on] ** 2).sum()
    w2 = ((event.v[on] - event.u[on]) ** 2).sum()  # (R ω)², ω the horizontal spin
    return 0.5 * m * v2 + 0.5 * 0.4 * m * w2


def trace_from(r, v, u, mode, params: Params | None = None, max_events=2000):
    """Events until rest from any mid-shot state (centres, velocities, slips, modes (16,))."""
    import jax
    import jax.numpy as jnp

    params = params or Params()
    k = sim.make_consts(params)
    step, init = _step_fn()
    s = init(k, jnp.asarray(np.asarray(r, float)), 0.0, 0.0)
    s = s._replace(v=jnp.asarray(v, float), u=jnp.asarray(u, float), mode=jnp.asarray(mode))
    refresh = jax.jit(lambda k, s, i: sim.refresh(k, s, jnp.stack([i, i])))
    for i in range(sim.N_BALLS):
        s = refresh(k, s, i)
    return _events(s, step, k, max_events)
