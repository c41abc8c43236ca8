"""What a fit may change: the physics constants (:data:`CONSTANTS`), their bounds and priors,
and the three power speeds; reading and setting them on a ``Params``.

Each line of :data:`CONSTANTS` is one ``Params`` path with its bounds, a Gaussian prior (1 σ,
around the starting value), the kind of shot that observes it (for the "record more" message)
and the collision models whose shots it acts on (``physics.model``): the seed model's cushion
friction is ``cushion_friction``, the realistic model's is the cushion nose's ``nose_friction``,
and only the realistic model has ball–ball friction (``ball_friction_b``; ``_a`` and ``_c`` are
held, :data:`HELD`: the features see one scale of the throw curve, not three numbers), Stronge's
frequency ratio and a spin that matters to a centre-struck shot (``spinning_friction``, through
the spin a cut shot gives the object ball). A constant a model does not use is not fitted.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from physics.params import Params

POWERS = (1, 2, 3)
BOTH = ("seed", "realistic")


@dataclass(frozen=True)
class Constant:
    """A fitted physics constant: its ``Params`` path, bounds, prior and who observes it."""

    path: str  # "section.key"
    lo: float
    hi: float
    prior_sigma: float  # 1 σ of the Gaussian prior around the starting value (same unit)
    observed_by: str  # the kind of shot that observes it, for the "record more" message
    models: tuple[str, ...] = BOTH  # the collision models it acts in


CONSTANTS: tuple[Constant, ...] = (
    Constant("physics.sliding_friction", 0.05, 0.6, 0.1,
             "shots where the cue ball meets a ball within ~1 m, still sliding (stun, follow)"),
    Constant("physics.rolling_friction", 0.002, 0.05, 0.005,
             'shots with a known launch speed ("speed" in the record) that stop on the cloth'),
    Constant("physics.restitution_ball", 0.7, 1.0, 0.05,
             "shots where the cue ball hits an object ball nearly full and both stop on the cloth"),
    Constant("physics.restitution_cushion", 0.5, 1.0, 0.1,
             "shots where the cue ball rebounds off a cushion and stops without a second one"),
    Constant("physics.cushion_friction", 0.0, 0.6, 0.15,
             "shots where the cue ball meets a cushion at 20–60° from square", ("seed",)),
    Constant("physics.nose_friction", 0.0, 0.6, 0.1,
             "shots where the cue ball meets a cushion at 20–60° from square", ("realistic",)),
    Constant("physics.ball_friction_b", 0.0, 0.4, 0.05,
             "cut shots of 20–50° whose object ball stops on the cloth (throw)", ("realistic",)),
    Constant("physics.cushion_omega_ratio", 1.05, 1.95, 0.2,
             "cushion rebounds at 30–70° from square", ("realistic",)),
    Constant("physics.spinning_friction", 0.0, 0.1, 0.01,
             "cut shots whose object ball then rebounds off a cushion", ("realistic",)),
)  # fmt: skip


# Constants a fit keeps at their starting values however many records it has, and why.
THROW_CURVE = ("ball–ball friction μ(v) = a + b·e^(−c·v) is one number to these features (rest "
               "positions of centre-struck shots): a and c held at their start, b fitted as its "
               "scale")
HELD: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("physics.ball_friction_a", ("realistic",), THROW_CURVE),
    ("physics.ball_friction_c", ("realistic",), THROW_CURVE),
)  # fmt: skip


def held(params: Params) -> list[tuple[str, str]]:
    """``(path, why)`` of the :data:`HELD` constants of this ``Params``' collision model."""
    return [(path, why) for path, models, why in HELD if params.physics.model in models]


def available(params: Params) -> list[Constant]:
    """The constants of :data:`CONSTANTS` this ``Params`` has and its collision model uses."""
    out = []
    for c in CONSTANTS:
        section, key = c.path.split(".")
        if hasattr(getattr(params, section, None), key) and params.physics.model in c.models:
            out.append(c)
    return out


def value(params: Params, path: str) -> float:
    section, key = path.split(".")
    return float(getattr(getattr(params, section), key))


def with_constants(params: Params, values: dict[str, float]) -> Params:
    """``params`` with ``{path: value}`` applied (a cheap ``dataclasses.replace``)."""
    by_section: dict[str, dict[str, float]] = {}
    for path, v in values.items():
        section, key = path.split(".")
        by_section.setdefault(section, {})[key] = float(v)
    return dataclasses.replace(params, **{
        s: dataclasses.replace(getattr(params, s), **kv) for s, kv in by_section.items()
    })  # fmt: skip


def with_speeds(params: Params, speeds) -> Params:
    """``params`` with the three power speeds ``speeds`` (m/s)."""
    return dataclasses.replace(params, powers=dataclasses.replace(
        params.powers, speeds=tuple(float(v) for v in speeds)))  # fmt: skip
