"""The event-driven simulation of one shot, as small stages (in the style of brax / jax-md):

- ``state``: ``Consts`` (from ``Params`` and ``physics.geometry``) and ``State``, event codes;
- ``motion``: motion laws between events (accelerations, mode changes, closed-form advance);
- ``events``: event times (cushion and drop lines, jaws, pair contacts) and their re-solving;
- ``collisions``: collision responses, one function per model, chosen by ``physics.model``;
- ``apply``: what an event does to the state (a dispatcher and one function per kind);
- ``queue``: the run loop of one shot and the work queue of a batch.

Everything is written for one table and batched with ``vmap`` at the edge
(``physics.simulator``). Importing these modules configures nothing: JAX is configured once by
``physics.jaxconfig`` (imported with ``physics``).

Speed (measured 2026-12-15 on the 2-core CPU, 48 lanes per core). Session 5: a step was taken
to cost about 200 fused XLA ops on 48-element arrays, so that their count mattered more than
their arithmetic. What cut it (same outcomes, bit for bit): an event computes and writes only
its two balls (one scatter per state array); a finished shot writes nothing (dropped scatter
rows) instead of a select per state field; a refresh's pair candidates are its two balls
against all 16 (no gathers of pair members); each lane carries its next event. Together
1.17–1.22× (quiet machine, 16 balls: 9,086 against 7,790 shots/s).

Session 7 (profiled: ``XLA_FLAGS=--xla_cpu_enable_xprof_traceme=true``, ``jax.profiler.trace``,
read with ``jax._src.lib._profile_data``). A step's time grows with its lanes in proportion (CPU
time per iteration: 16 lanes 106 µs, 48 lanes 341 µs): the arithmetic per lane is what costs, not
the count of ops, and a few kernels hold most of it: the exact contact solves
(``roots.quartic_first_contact``, two per lane, their Newton steps a long chain per element),
Stronge's cushion response, the (value, index) reduction of ``argmin`` over the 120 pair times.
Kept: the table's lines and facings summed out by hand, not matrix-vector ``dot`` (11 library calls
per event; outcomes move by 5e-13 m at most); in the work queue (``queue.step_batch``) the cushion
response only on the lanes whose event is a bounce (16 lanes of 48 at a time, a second round in the
~1 % of steps with more) and the exact contact solves only for the picks that are possible (40 of
96 at a time; 29 % of picks are; ``queue.compacted``); ``events.argmin`` (the minimum, then the
least index: 3.4 against 25 µs) for the state's event times. Not kept: that ``argmin`` where its
input is computed in the same fusion (``wall_event``, ``_smallest``: no gain measured, and each of
its two reductions may recompute the input), an optimization barrier before the quartic (no
change), ``--xla_cpu_use_thunk_runtime=false`` (no change), ``EXACT_CONTACTS = 3`` with 56 slots
(0.87× of the kept code), the compacted solves with a fallback to every lane (``lax.cond``: each
solve compiled twice, the compile 1.29× longer). Together 1.26–1.35× on the bench's two queues (A/B
in one process against the code before, interleaved, two runs of 8 rounds, load 5–8 on the 2 cores:
ratios, not absolute rates; README), the compile 1.05–1.10× longer; the outcomes move by 5e-13 m at
most on the bench's shots. The slots in proportion to a queue's lanes: the small queue (16 lanes)
1.22× (with 48 lanes' slots 1.00×).

What did not help before: unrolling the Stronge root's Newton loop (about 1.35× slower: XLA
recomputes its sines across fusions; with an optimization barrier per step 1.9× slower), 96 or
24 lanes instead of 48, ``EXACT_CONTACTS`` 1 or 3 instead of 2 (3: 2 % fewer events, slower).
Events of a 16-ball shot: 58 % mode changes, 18 % cushions, 15 % pair collisions, 7 % rechecks
of a pair's bound, 2 % jaws and drop lines.
"""

from physics.sim.apply import apply_event
from physics.sim.collisions import MODELS
from physics.sim.events import next_event, refresh
from physics.sim.motion import accelerations, advance, slip, spin
from physics.sim.queue import (
    Outcome,
    initial_state,
    pending,
    run,
    run_queue,
    step,
    step_batch,
)
from physics.sim.state import (
    GONE,
    KIND_PAIR,
    KIND_TRANSITION,
    KIND_WALL,
    N_BALLS,
    N_DROPS,
    N_FACINGS,
    N_JAWS,
    N_LINES,
    PAIR_I,
    PAIR_J,
    ROLLING,
    SLIDING,
    STILL,
    Consts,
    State,
    make_consts,
)

__all__ = [
    "GONE", "KIND_PAIR", "KIND_TRANSITION", "KIND_WALL", "MODELS", "N_BALLS", "N_DROPS",
    "N_FACINGS", "N_JAWS", "N_LINES", "PAIR_I", "PAIR_J", "ROLLING", "SLIDING", "STILL", "Consts",
    "Outcome", "State", "accelerations", "advance", "apply_event", "initial_state", "make_consts",
    "next_event", "pending", "refresh", "run", "run_queue", "slip", "spin", "step", "step_batch",
]  # fmt: skip
