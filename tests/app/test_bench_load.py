"""``poolbot bench load`` end to end on a small load: it starts the real server on 127.0.0.1,
fills the disk, floods the link, and reports each figure (the figures themselves are the
benchmark's, printed by it; here only that every stage ran and recovered)."""

from __future__ import annotations

import json

from app.cli import main


def test_bench_load_runs_every_stage_and_the_server_recovers(capsys):
    rc = main(["bench", "load", "--plans", "3", "--cancels", "3", "--uploads", "1",
               "--upload-mp", "1", "--noise-s", "0.5", "--json"])
    assert rc in (0, 1)  # 1: a target missed on a loaded machine, still a full report
    out = json.loads(capsys.readouterr().out)
    assert out["cancel"]["cancels"] == 3 and out["warmup"]["cancels"] == 3
    assert out["cancel"]["stop_p99_s"] >= out["cancel"]["stop_p50_s"] > 0  # stops were pressed
    assert out["cancel"]["refused_past_default_bound"] == out["cancel"]["tried_past_default_bound"]
    assert out["disk"]["state_while_full"] == "full" and out["disk"]["recover_s"] is not None
    assert out["disk"]["busy_after"] is False
    assert out["memory"]["statuses"] == [200]
    assert set(out["noise"]) == {"random", "55"}
