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
"""

from physics.sim.apply import apply_event
from physics.sim.collisions import MODELS
from physics.sim.events import next_event, refresh
from physics.sim.motion import accelerations, advance, slip, spin
from physics.sim.queue import Outcome, initial_state, run, run_queue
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
    "next_event", "refresh", "run", "run_queue", "slip", "spin",
]  # fmt: skip
