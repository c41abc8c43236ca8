"""The simulator's data: its constants (``Consts``, from ``Params`` and the table geometry), the
state of one shot (``State``), and the fixed numbers and index tables every stage shares.

Both are pytrees passed explicitly into pure functions. ``Consts`` holds traced numbers (a new
value never recompiles) and one static field, ``model``, the name of the collision responses:
a compile-time choice (``physics.sim.collisions``).

Event codes of a ball's "wall" cache: 0–3 cushion lines (y=R, x=L−R, y=W−R, x=R), 4–9 drop line
of pocket 0–5, 10–21 the rounded nose of jaw ``2 p + j`` of pocket ``p``, 22–33 the facing of
jaw ``2 p + j`` (``physics.geometry``).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from physics.errors import BadInput
from physics.geometry import table_geometry

N_BALLS = 16
GONE, STILL, ROLLING, SLIDING = 0, 1, 2, 3
N_LINES, N_DROPS, N_JAWS, N_FACINGS = 4, 6, 12, 12
KIND_TRANSITION, KIND_WALL, KIND_PAIR = 0, 1, 2

PAIR_I, PAIR_J = np.triu_indices(N_BALLS, 1)  # 120 unordered pairs
PAIR_INDEX = -np.ones((N_BALLS, N_BALLS), np.int64)  # (16, 16) pair of two balls; -1: none
PAIR_INDEX[PAIR_I, PAIR_J] = np.arange(len(PAIR_I))
PAIR_INDEX[PAIR_J, PAIR_I] = np.arange(len(PAIR_I))
# (16, 15) the pairs of each ball
PAIRS_OF = np.array([[PAIR_INDEX[i, j] for j in range(N_BALLS) if j != i] for i in range(16)])

MAX_TIME = 120.0  # s: a shot still moving then is stopped (a guard, not physics)


@dataclasses.dataclass(frozen=True)
class Consts:
    """Numbers of the simulator (traced), and the collision model's name (static)."""

    R: jax.Array
    L: jax.Array
    W: jax.Array
    e_ball: jax.Array
    e_cushion: jax.Array
    mu_cushion: jax.Array
    mu_s: jax.Array
    mu_r: jax.Array
    mu_sp: jax.Array  # spinning friction (spin about the vertical)
    g: jax.Array
    v_sink: jax.Array
    corner_gap: jax.Array  # rail length removed at a corner pocket, rounded nose included, m
    side_gap: jax.Array  # half the rail gap of a side pocket, rounded noses included, m
    dt: jax.Array  # path sampling step, s
    max_time: jax.Array  # s: a shot still moving then is stopped (a guard, not physics)
    line_n: jax.Array  # (4, 2) inward normals of the cushion lines
    line_o: jax.Array  # (4,) offsets: on the table n·r - o >= 0
    drop_n: jax.Array  # (6, 2)
    drop_o: jax.Array  # (6,)
    drop_on: jax.Array  # (6,) bool
    pockets: jax.Array  # (6, 2) pocket centres
    jaws: jax.Array  # (12, 2) centres of the rounded noses of the jaws
    jaw_r: jax.Array  # (12,) their radii: a centre meets one at R + jaw_r
    facing_n: jax.Array  # (12, 2) facing normals into the throat
    facing_o: jax.Array  # (12,) a centre touches facing q where facing_n·r - facing_o = 0
    facing_dir: jax.Array  # (12, 2) facing directions, from the jaw point inwards
    facing_lo: jax.Array  # (12,) the contact's extent: facing_dir·r in [facing_lo, facing_hi]
    facing_hi: jax.Array  # (12,)
    # The realistic model's constants (physics.sim.realistic; unused by "seed").
    bb_a: jax.Array  # Alciatore ball-ball friction a + b exp(-c |slip|)
    bb_b: jax.Array
    bb_c: jax.Array  # s/m
    mu_nose: jax.Array  # ball-cushion friction at the nose
    h_nose: jax.Array  # cushion nose height above the cloth, m
    omega_ratio: jax.Array  # Stronge's tangential / normal frequency ratio
    model: str = "seed"  # collision responses (static: a compile-time choice)

    def replace(self, **changes) -> Consts:
        return dataclasses.replace(self, **changes)


jax.tree_util.register_dataclass(
    Consts,
    data_fields=[f.name for f in dataclasses.fields(Consts) if f.name != "model"],
    meta_fields=["model"],
)


def make_consts(params) -> Consts:
    """The simulator's constants of ``params`` (an unknown collision model is a BadInput)."""
    from physics.sim.collisions import MODELS

    b, ph = params.ball, params.physics
    if ph.model not in MODELS:
        raise BadInput(
            f"unknown collision model physics.model = {ph.model!r}",
            hint=f"known models: {', '.join(sorted(MODELS))}",
        )
    g = table_geometry(params)
    along_jaw = np.sum(g.facing_dir * g.jaws, 1)  # facing_dir·(jaw point)
    f = lambda x: jnp.asarray(x, jnp.float64)  # noqa: E731
    return Consts(
        R=f(b.radius), L=f(g.length), W=f(g.width),
        e_ball=f(ph.restitution_ball), e_cushion=f(ph.restitution_cushion),
        mu_cushion=f(ph.cushion_friction), mu_s=f(ph.sliding_friction),
        mu_r=f(ph.rolling_friction), mu_sp=f(ph.spinning_friction), g=f(ph.gravity),
        v_sink=f(ph.sink_speed), corner_gap=f(g.corner_gap), side_gap=f(g.side_gap),
        dt=f(ph.time_step), max_time=f(MAX_TIME),
        line_n=f(g.line_n), line_o=f(g.line_o), drop_n=f(g.drop_n), drop_o=f(g.drop_o),
        drop_on=jnp.asarray(g.pocket_present), pockets=f(g.pockets), jaws=f(g.jaw_centres),
        jaw_r=f(g.jaw_radii), facing_n=f(g.facing_n), facing_o=f(g.facing_o),
        facing_dir=f(g.facing_dir), facing_lo=f(g.facing_span[:, 0] + along_jaw),
        facing_hi=f(g.facing_span[:, 1] + along_jaw),
        bb_a=f(ph.ball_friction_a), bb_b=f(ph.ball_friction_b), bb_c=f(ph.ball_friction_c),
        mu_nose=f(ph.nose_friction), h_nose=f(ph.nose_height),
        omega_ratio=f(ph.cushion_omega_ratio), model=ph.model,
    )  # fmt: skip


class State(NamedTuple):
    """One shot: every ball's motion now and the cached times of its next events."""

    t: jax.Array  # () current time, s
    r: jax.Array  # (16, 2) centres, m
    v: jax.Array  # (16, 2) velocities, m/s
    u: jax.Array  # (16, 2) slip velocities of the contact points with the cloth, m/s
    w_z: jax.Array  # (16,) spin about the vertical, rad/s (no effect on the centres' paths)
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
