"""``poolbot simulate`` and ``poolbot bench physics`` through the real command line (in process)."""

import json
import math

import numpy as np

from app.cli import main
from physics import table_state
from physics.layouts import random_layout
from physics.params import Params

R = Params().ball.radius


def state_file(tmp_path, *balls):
    arr = np.full((16, 2), np.nan)
    for i, xy in enumerate(balls):
        arr[i] = xy
    path = tmp_path / "state.txt"
    table_state.write(path, arr)
    return str(path)


def test_simulate_json_straight_pot(tmp_path, capsys):
    L = Params().table.length
    # Cue ball behind ball 1 on the line to the side pocket 1 at (L/2, 0): a straight pot.
    path = state_file(tmp_path, (L / 2, 0.6), (L / 2, 0.3))
    rc = main(["simulate", path, "--angle", "270", "--degrees", "--speed", "2.0", "--json",
               "--paths"])  # fmt: skip
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["first_contact"] == 1
    assert [1, 1] in out["pocketed"]
    assert out["scratch"] is False
    assert out["final"][1] is None and out["final"][0] is not None
    assert out["rest_time"] > 0
    # The path starts at the cue ball's position, sampled every dt.
    cue_path = out["paths"]["balls"]["0"]
    assert math.dist(cue_path[0], (L / 2, 0.6)) < 1e-4
    assert out["paths"]["dt"] == Params().physics.time_step


def test_simulate_text_and_bad_input(tmp_path, capsys):
    path = state_file(tmp_path, (0.5, 0.5), (1.0, 0.5))
    assert main(["simulate", path, "--angle", "0", "--power", "1"]) == 0
    text = capsys.readouterr().out
    assert "first contact: ball 1" in text
    assert main(["simulate", path, "--angle", "0", "--speed", "-1"]) == 2
    err = capsys.readouterr().err
    assert "out of range" in err and "hint:" in err
    bad = tmp_path / "bad.txt"
    bad.write_text("this is not a table state\n")
    assert main(["simulate", str(bad), "--angle", "0"]) == 2
    assert "hint:" in capsys.readouterr().err


def test_bench_layouts_and_agreement():
    from physics import bench

    p = Params()
    balls = random_layout(p, np.random.default_rng(0), 16)
    on = ~np.isnan(balls[:, 0])
    assert on.sum() == 16
    d = np.linalg.norm(balls[:, None] - balls[None], axis=-1) + np.eye(16)
    assert d.min() > 2 * R
    two = random_layout(p, np.random.default_rng(0), 2)
    assert (~np.isnan(two[:, 0])).sum() == 2 and not np.isnan(two[0, 0])
    angles, speeds = bench.candidates()
    assert len(angles) == 1080 and set(speeds) == {1.0, 2.5, 4.0}

    class Ours:
        first_contact = np.array([3, -1, 5])
        pocket = np.full((3, 16), -1)

    Ours.pocket[0, 3] = 2
    ref = {"first_contact": [3, -1, -2], "pocketed": [[[3, 2]], [[7, 1]], []]}
    agree = bench.compare(Ours, ref, np.arange(3))
    assert agree["shots"] == 2 and agree["pooltool_errors"] == 1
    assert agree["first_contact_agree"] == 1.0
    assert agree["pocketed_agree"] == 0.5


def test_a_one_shot_command_called_in_process_leaves_the_collector_as_it_found_it(tmp_path):
    """`poolbot plan` runs without the cyclic garbage collector (a start-up cost), but a caller
    in the same process (a script, these tests) gets its collector back, even after an error."""
    import gc

    assert gc.isenabled()
    assert main(["plan", str(tmp_path / "missing.json")]) == 2
    assert gc.isenabled()


def test_the_core_scaling_probe_measures_parallel_throughput():
    """The bench's host probe: two processes at once do between about one (a host lending one
    core's time) and two (two free cores) times one process's work; never more."""
    from physics import bench

    factor = bench.core_scaling(2)
    assert 0.5 < factor < 2.0 * 1.25  # timing noise: a run's own spread is well under 25 %
