"""The fit's one-call batches (physics.calibrate.batch) give exactly what the simulator gives
shot by shot, for many tables under several parameter sets at once; the constants fitted are
those the collision model in use acts on."""

from __future__ import annotations

import numpy as np

from physics import simulate
from physics.calibrate import available, held
from physics.calibrate.batch import simulate_many
from physics.layouts import random_layout
from physics.params import Params


def test_many_tables_and_parameter_sets_in_one_call_match_the_simulator():
    params = Params()
    slow = params.with_values({"physics": {"rolling_friction": 0.014, "restitution_cushion": 0.8}})
    rng = np.random.default_rng(5)
    tables = np.stack([random_layout(params, rng, n) for n in (2, 4, 6)])
    m = 60
    table_of = rng.integers(0, len(tables), m)
    params_of = rng.integers(0, 2, m)
    angles = rng.uniform(0, 2 * np.pi, m)
    speeds = rng.choice([0.8, 2.5, 4.5], m)
    out = simulate_many(tables, [params, slow], table_of, params_of, angles, speeds)
    for t in range(len(tables)):
        for p, model in enumerate((params, slow)):
            sel = np.flatnonzero((table_of == t) & (params_of == p))
            if not len(sel):
                continue
            ref = simulate(tables[t], angles[sel], speeds[sel], model)
            np.testing.assert_array_equal(out.first_contact[sel], ref.first_contact)
            np.testing.assert_array_equal(out.pocket[sel], ref.pocket)
            np.testing.assert_allclose(out.final[sel], ref.final, atol=1e-12)
    # The two parameter sets differ somewhere: the batch did not run one set for all.
    same = simulate_many(tables, [params], table_of, np.zeros(m, int), angles, speeds)
    moved = np.nan_to_num(same.final - out.final)[params_of == 1]
    assert np.abs(moved).max() > 1e-3


def test_the_constants_fitted_are_those_of_the_collision_model():
    realistic = {c.path for c in available(Params())}
    seed = {c.path for c in available(Params().with_values({"physics": {"model": "seed"}}))}
    assert "physics.nose_friction" in realistic and "physics.cushion_friction" not in realistic
    assert {"physics.ball_friction_b", "physics.cushion_omega_ratio",
            "physics.spinning_friction"} <= realistic
    # The throw curve μ(v) = a + b·e^(−c·v) is one scale to rest positions: a and c are held.
    assert not {"physics.ball_friction_a", "physics.ball_friction_c"} & realistic
    assert {p for p, _ in held(Params())} == {"physics.ball_friction_a", "physics.ball_friction_c"}
    assert held(Params().with_values({"physics": {"model": "seed"}})) == []
    assert "physics.cushion_friction" in seed and "physics.nose_friction" not in seed
    assert "physics.ball_friction_b" not in seed
