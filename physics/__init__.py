"""Parameters, table geometry, the batch JAX simulator, pool rules and the shot planner.

Public API (DESIGN.md):
    physics.Params, physics.simulate(balls, angles, speeds, params, paths=False), physics.plan(...)
"""

from physics import jaxconfig
from physics.errors import BadInput
from physics.params import Params

jaxconfig.configure()  # the one place JAX is configured, before it loads

__all__ = ["BadInput", "Params", "simulate", "plan"]


def __getattr__(name):
    # JAX loads only when the simulator or planner is first used.
    if name == "simulate":
        from physics.simulator import simulate

        return simulate
    if name == "plan":
        from physics.planner import plan

        return plan
    raise AttributeError(name)
