"""``poolbot calibrate``: the table's constants fitted from the robot's own shot records.

What is fitted: the physics constants of the collision model in use (``constants``: one line
each, with bounds, a prior and the kind of shot that observes it), the three power speeds, the
execution noise (aim σ, speed σ) and the model error left after the fit (``noise.model_rel``).

The method — errors-in-variables least squares with a robust loss (Cauchy, then bounded as the
rounds anneal the position scale), each record's aim and speed two nuisance unknowns with the
noise model as their prior (``problem``), a global coordinate search and zoom grids of each
record's shot (``search``), finite-difference derivatives and the nuisances projected out
(``jacobian``), Levenberg–Marquardt rounds and a profile step of the constants known worst
(``solve``), uncertainties from the curvature and the model error (``result``), whether the
records observe each figure to the target precision (``observe``: its 95 % interval by the
curvature within ±3 %, and the objective's rise with it 3 % off past the 95 % likelihood-ratio
threshold, 3.84; else "not observed to ±3 % by these records", still fitted), the residual
table and report (``report``), the command (``command``). Every simulation step is one batch
of all records × all candidates (``batch``): the informative features only (``features``: where
the cue ball and the first object ball stop, first contact, balls dropped).

What the records cannot tell
    Rest positions do not change when every launch speed² and both frictions are scaled alike
    (the balls run the same paths, only slower; the realistic model's ball–ball friction depends
    on the slip speed, which breaks this only weakly): only ``v_p² / μ_r`` and ``μ_s / μ_r``
    are observed. The scale is fixed from a known quantity: records with a known launch speed
    (``"speed"``, a tight prior of ``KNOWN_SPEED_REL``). Without them rolling friction keeps its
    starting value (its prior; reported unobserved) and the speeds absorb the scale, which
    predicts the same paths, so the planner plays the same.
"""

from physics.calibrate.command import main, register, screen
from physics.calibrate.constants import (
    CONSTANTS,
    POWERS,
    Constant,
    available,
    held,
    value,
    with_constants,
    with_speeds,
)
from physics.calibrate.features import nominal_speed
from physics.calibrate.problem import KNOWN_SPEED_REL
from physics.calibrate.report import report, residual_table
from physics.calibrate.result import TARGET_REL, FitResult
from physics.calibrate.solve import MIN_RECORDS, ROUNDS, fit

__all__ = [
    "CONSTANTS", "KNOWN_SPEED_REL", "MIN_RECORDS", "POWERS", "ROUNDS", "TARGET_REL", "Constant",
    "FitResult", "available", "fit", "held", "main", "nominal_speed", "register", "report",
    "residual_table", "screen", "value", "with_constants", "with_speeds",
]  # fmt: skip
