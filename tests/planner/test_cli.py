"""``poolbot plan`` and ``poolbot selfplay`` through the real command line (in process)."""

import json
import math

import numpy as np

from app.cli import main
from physics import position, table_state
from physics.params import Params

# The same small planner as test_planner.py, so the simulator compiles once for the suite.
FAST_TOML = """[planner]
angle_step_deg = 8.0
robust_top = 8
robust_samples = 32
"""


def write_state(tmp_path, balls):
    path = tmp_path / "state.txt"
    table_state.write(path, balls)
    params = tmp_path / "poolbot.toml"
    params.write_text(FAST_TOML)
    return str(path), str(params)


def straight_in():
    aim = position.pocket_aims(Params())[0][3]
    d = np.array([1.0, 1.0]) / math.sqrt(2)
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1], balls[9] = aim - 0.55 * d, aim - 0.3 * d, (0.3, 0.2)
    return balls


def test_plan_json_prints_one_plan_object(tmp_path, capsys):
    state, params = write_state(tmp_path, straight_in())
    rc = main(["plan", state, "--group", "solids", "--json", "--params", params, "--no-paths"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["shot"]["power"] in (1, 2, 3)
    assert out["predicted"]["first_contact"] == 1


def test_plan_text_names_the_shot_and_why(tmp_path, capsys):
    state, params = write_state(tmp_path, straight_in())
    assert main(["plan", state, "--group", "solids", "--params", params, "--no-paths"]) == 0
    text = capsys.readouterr().out
    assert "shot:" in text and "why:" in text and "runner-up" in text


def test_no_shot_exits_1_with_a_hint(tmp_path, capsys):
    balls = np.full((16, 2), np.nan)
    balls[0] = (0.9, 0.46)
    state, params = write_state(tmp_path, balls)
    assert main(["plan", state, "--params", params]) == 1
    err = capsys.readouterr().err
    assert "no shot" in err and "hint:" in err


def test_bad_state_file_exits_2_with_the_line(tmp_path, capsys):
    path = tmp_path / "state.txt"
    path.write_text("0.5, 0.5\n" * 15 + "0.5; 0.4\n")
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert "line 16" in err and "hint:" in err


def test_json_state_and_missing_file(tmp_path, capsys):
    path = tmp_path / "state.json"
    path.write_text(json.dumps({"balls": [[0.5, 0.5]] + [None] * 14}))
    assert main(["plan", str(path)]) == 2
    assert "16 entries" in capsys.readouterr().err
    assert main(["plan", str(tmp_path / "nothing.txt")]) == 2


def test_selfplay_refuses_zero_racks(capsys):
    assert main(["selfplay", "--racks", "0"]) == 2


def test_selfplay_refuses_an_impossible_model_error(capsys):
    assert main(["selfplay", "--racks", "1", "--model-error", "0.7"]) == 2
    assert "--model-error" in capsys.readouterr().err
