"""``poolbot bench pipeline`` end to end, on a coarse planner so that it is quick: it runs the
virtual robot, presses take-shot, and prints every stage's figures (``--json``: one object)."""

from __future__ import annotations

import json

from app.cli import main

COARSE_PLANNER = """\
[planner]
angle_step_deg = 30.0
robust_top = 2
robust_samples = 4
alternatives = 1
"""
STAGES = ("button_to_request", "photo", "vision", "plan", "send", "total", "receipt")


def test_bench_pipeline_times_every_stage_of_a_real_take_shot(tmp_path, capsys):
    params = tmp_path / "poolbot.toml"
    params.write_text(COARSE_PLANNER)
    assert main(["bench", "pipeline", "--params", str(params), "--runs", "1", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)  # one JSON object, nothing else
    (run,) = figures["runs"]
    assert run["outcome"] == "sent" and run["machine"] == "shot_executed", run
    assert run["balls_on_table"] >= 2
    for stage in STAGES:
        assert run[stage] is not None and run[stage] >= 0, stage
        assert figures[f"{stage}_median_s"] == run[stage]
    # The total runs from the button to the shot frame: it holds every stage before it.
    before = sum(run[s] for s in ("button_to_request", "photo", "vision", "plan"))
    assert run["total"] >= before
    assert set(run["planner"]) >= {"sweep", "total"}
    assert figures["target_met"] == (run["total"] <= figures["target_s"])


def test_bench_pipeline_needs_a_run(capsys):
    assert main(["bench", "pipeline", "--runs", "0"]) == 2
    err = capsys.readouterr().err
    assert "--runs 0" in err and "hint:" in err
