"""Self-play's table handling and its baseline player (the full runs are the benchmark)."""

import math

import numpy as np
import pytest

from physics import layouts, position, selfplay, table_state
from physics.params import Params

P = Params()
R = P.ball.radius
ANGLE = 1e-9  # rad


def test_baseline_aims_the_easiest_straight_pot():
    aim = position.pocket_aims(P)[0][3]
    d = np.array([1.0, 1.0]) / math.sqrt(2)
    balls = np.full((16, 2), np.nan)
    balls[0], balls[1], balls[2] = aim - 0.55 * d, aim - 0.3 * d, (0.3, 0.5)
    angle, power, intent = selfplay.baseline_shot(balls, "solids", P)
    assert angle == pytest.approx(math.pi / 4, abs=ANGLE) and power == 2 and intent == "pot"


def test_baseline_without_a_pot_plays_the_nearest_clear_ball():
    balls = np.full((16, 2), np.nan)
    closed = P.with_values({"table": {"corner_mouth": 0.0, "side_mouth": 0.0}})
    balls[0], balls[3], balls[9] = (0.5, 0.46), (0.7, 0.46), (0.6, 0.46)
    balls[5] = (0.5, 0.2)
    angle, _, intent = selfplay.baseline_shot(balls, "solids", closed)
    # 3 is nearer but behind the 9
    assert angle == pytest.approx(3 * math.pi / 2, abs=ANGLE) and intent == "safety"


def test_baseline_cuts_the_ball_when_the_full_hit_is_blocked():
    balls = np.full((16, 2), np.nan)
    closed = P.with_values({"table": {"corner_mouth": 0.0, "side_mouth": 0.0}})
    balls[0], balls[3], balls[9] = (0.5, 0.46), (0.7, 0.46), (0.6, 0.46 + 1.5 * R)
    angle, _, _ = selfplay.baseline_shot(balls, "solids", closed)
    assert selfplay.first_hit(balls, angle, closed) == 3
    assert angle == pytest.approx(2 * math.pi - math.asin(0.6 * 2 * R / 0.2), abs=ANGLE)


def test_first_hit_is_the_nearest_ball_on_the_path():
    balls = np.full((16, 2), np.nan)
    balls[0], balls[4], balls[12] = (0.5, 0.46), (0.9, 0.46 + 1.9 * R), (1.2, 0.46)
    assert selfplay.first_hit(balls, 0.0, P) == 4
    assert selfplay.first_hit(balls, math.radians(-3.0), P) == 12
    assert selfplay.first_hit(balls, math.pi, P) == -1


def test_observed_table_is_valid_and_close_to_the_truth():
    balls = layouts.rack(P, np.random.default_rng(1))
    seen = selfplay.observe(balls, P, np.random.default_rng(2))
    table_state.validate(seen, P)
    assert np.nanmax(np.abs(seen - balls)) < 6 * P.noise.position


def test_a_view_with_a_ball_in_a_pocket_mouth_falls_back_to_the_truth():
    from physics import position

    # The seed's pockets, gone on the mouth line: the cloth's corner is then in the pocket, so
    # a noisy view (kept on the cloth) can put a ball there. Behind real facings' drop line it
    # never can.
    seed_pockets = {f"{kind}_{key}": 0.0 for kind in ("corner", "side")
                    for key in ("facing_angle", "jaw_radius", "depth")}  # fmt: skip
    p = P.with_values({"table": seed_pockets})
    balls = layouts.rack(p, np.random.default_rng(1))
    aims, normals = position.pocket_aims(p)[:2]
    for back in np.arange(0.0, 4 * R, 0.0005):  # the first place before pocket 2 off its mouth
        balls[5] = aims[2] - back * normals[2]
        if table_state.in_pocket(*balls[5], p) < 0:
            break
    shaky = p.with_values({"noise": {"position": 0.02}})
    views = [selfplay.observe(balls, shaky, np.random.default_rng(k)) for k in range(20)]
    assert any(v is balls for v in views)  # some noisy views put ball 5 in the pocket
    for v in views:
        table_state.validate(v, p)


def test_a_break_leaves_a_valid_table_with_the_cue_ball_and_the_eight_up():
    for k in range(3):
        after = selfplay.break_rack(P, np.random.default_rng([1, k]))
        table_state.validate(after, P)
        assert not np.isnan(after[0, 0]) and not np.isnan(after[8, 0])


def test_interrupted_games_report_the_games_played_to_the_end(monkeypatch):
    """Ctrl-C (or SIGTERM through the CLI) in a long ``--games`` run: the figures of the games
    finished, the one in play dropped."""
    calls = []

    def fake_game(players, breaker, params, rng, sides, table, log, lie_rng):
        calls.append(breaker)
        if len(calls) == 3:
            sides["robot"].shots += 99  # a game in play when interrupted: not counted
            raise KeyboardInterrupt
        sides[breaker].broke += 1
        sides["robot"].shots += 10
        sides["robot"].won += 1
        return "won"

    monkeypatch.setattr(selfplay, "play_game", fake_game)
    figures = selfplay.run_games(5, 0, Params())
    assert figures["interrupted"] and figures["games"] == 2 and figures["asked"] == 5
    assert figures["won_games"] == 2 and figures["won"] == 1.0
    assert figures["robot"]["shots"] == 20 and figures["robot"]["broke"] == 1
    assert figures["opponent_side"]["broke"] == 1


def test_interrupted_racks_report_the_racks_finished(monkeypatch):
    calls = []

    def fake_rack(start, player, params, rng, stats, log, table, practice):
        calls.append(player)
        if len(calls) == 4:  # rack 2, the baseline's turn: rack 2 is dropped for both
            raise KeyboardInterrupt
        stats.shots += 5
        stats.racks += 1

    monkeypatch.setattr(selfplay, "play_rack", fake_rack)
    monkeypatch.setattr(selfplay, "break_rack", lambda table, rng: None)
    stats = selfplay.run(5, 0, Params())
    assert stats["planner"].racks == stats["baseline"].racks == 1
    assert stats["planner"].shots == stats["baseline"].shots == 5


def test_sigterm_stops_a_long_run_like_ctrl_c():
    import os
    import signal
    import time

    from app.cli.selfplay import _terminate_as_interrupt

    previous = signal.getsignal(signal.SIGTERM)
    with _terminate_as_interrupt(), pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the signal arrives first
    assert signal.getsignal(signal.SIGTERM) is previous


def test_self_play_targets_judge_the_figures_given():
    """The printed targets follow the figures: pot success, scratches, the prediction's gap
    (5 points) and balls per visit against the baseline's (2x), for racks and whole games."""
    from app.cli.selfplay import _targets

    good = {"pot_success": 0.90, "predicted_pot_success": 0.92, "scratches_per_shot": 0.01,
            "balls_per_visit": 1.0, "pot_attempts": 100}  # fmt: skip
    checks = _targets(good, {"balls_per_visit": 0.45})
    assert set(checks) == {"pot_success", "scratch", "prediction", "balls_per_visit"}
    assert all(line.endswith(" met") for line in checks.values()), checks
    bad = dict(good, pot_success=0.80, predicted_pot_success=0.90, scratches_per_shot=0.03)
    checks = _targets(bad, {"balls_per_visit": 0.55})
    assert all(line.endswith("NOT met") for line in checks.values()), checks
    assert "10.0 points" in checks["prediction"]
    alone = _targets(dict(good, predicted_pot_success=None))  # no baseline, no prediction
    assert set(alone) == {"pot_success", "scratch"}
