"""The simulator against the analytic results of the physics issue, with named tolerances."""

import math
from pathlib import Path

import numpy as np
import pytest

import physics
from physics import sim
from physics.layouts import random_layout
from physics.params import Params
from physics.trace import energy, trace, trace_from

R = 0.0286
POSITION_TOL = 1e-6  # m: closed-form results agree to float64 precision, well inside this
TIME_TOL = 1e-6  # s
SPEED_TOL = 1e-6  # m/s
CUT_ANGLE_TOL_DEG = 0.05  # thin cut: object ball along the line of centres
OVERLAP_TOL = 1e-9  # m: no two balls ever closer than 2R by more than this
ENERGY_TOL = 1e-12  # J: round-off allowance on "energy never increases"
SPLIT_TOL = 1e-9  # m, s: a batch split over cores against one queue


def big_table(**physics_values) -> Params:
    """A 6 m × 3 m table with no pockets: room for a ball to slide and roll out undisturbed. The
    seed's collision model (its closed forms are what these tests check; the realistic model's
    responses are tested in test_collide_realistic.py)."""
    return Params().with_values(
        {
            "table": {"length": 6.0, "width": 3.0, "corner_mouth": 0.0, "side_mouth": 0.0},
            "physics": {"model": "seed", **physics_values},
        }
    )


def table(*centres):
    balls = np.full((16, 2), np.nan)
    for i, c in enumerate(centres):
        if c is not None:
            balls[i] = c
    return balls


def test_slide_then_roll_then_stop_matches_closed_form():
    p = big_table()
    mu_s, mu_r, g = 0.2, 0.01, 9.807
    v0 = 1.0
    events = trace(table((0.5, 1.5)), 0.0, v0, p)
    assert [e.kind for e in events] == ["transition", "transition"]
    roll, stop = events
    slide_distance = 12 * v0**2 / (49 * mu_s * g)
    assert roll.r[0, 0] - 0.5 == pytest.approx(slide_distance, abs=POSITION_TOL)
    assert roll.v[0, 0] == pytest.approx(5 / 7 * v0, abs=SPEED_TOL)
    assert roll.time == pytest.approx(2 * v0 / (7 * mu_s * g), abs=TIME_TOL)
    roll_distance = (5 / 7 * v0) ** 2 / (2 * mu_r * g)
    assert stop.r[0, 0] - 0.5 == pytest.approx(slide_distance + roll_distance, abs=POSITION_TOL)
    assert stop.time == pytest.approx(roll.time + 5 / 7 * v0 / (mu_r * g), abs=TIME_TOL)
    out = physics.simulate(table((0.5, 1.5)), [0.0], [v0], p)
    assert out.final[0, 0, 0] == pytest.approx(stop.r[0, 0], abs=POSITION_TOL)
    assert out.rest_time[0] == pytest.approx(stop.time, abs=TIME_TOL)


def test_object_ball_hit_by_a_rolling_cue_ball_slides_then_rolls_on():
    # Head-on: the object ball leaves at (1 + e)/2 of the cue ball's speed with no spin, slides,
    # rolls and stops; its run is closed form. (A regression: it used to stop dead when its
    # sliding ended at the same moment as the cue ball's.)
    p = big_table()
    mu_s, mu_r, g, e = 0.2, 0.01, 9.807, Params().physics.restitution_ball
    v0, x0, x1 = 1.0, 0.5, 1.0
    slide = 12 * v0**2 / (49 * mu_s * g)
    v_contact = math.sqrt((5 / 7 * v0) ** 2 - 2 * mu_r * g * (x1 - x0 - 2 * R - slide))
    v_obj = (1 + e) / 2 * v_contact
    run = 12 * v_obj**2 / (49 * mu_s * g) + (5 / 7 * v_obj) ** 2 / (2 * mu_r * g)
    out = physics.simulate(table((x0, 1.5), (x1, 1.5)), [0.0], [v0], p)
    assert out.final[0, 1, 0] - x1 == pytest.approx(run, abs=POSITION_TOL)


def _first_pair_event(events):
    return next(i for i, e in enumerate(events) if e.kind == "pair")


@pytest.mark.parametrize("cut_deg", [0.0, 30.0, 60.0])
def test_stun_shot_leaves_at_right_angle(cut_deg):
    """Sliding without spin at impact: the cue ball leaves perpendicular to the object ball."""
    p = big_table(restitution_ball=1.0)
    phi = math.radians(cut_deg)
    cue = np.array([1.0, 1.5])
    # Object ball placed so the contact happens after 1 mm of travel, at cut angle phi.
    contact = cue + np.array([0.001, 0.0])
    obj = contact + 2 * R * np.array([math.cos(phi), math.sin(phi)])
    events = trace(table(cue, obj), 0.0, 3.0, p)
    hit = events[_first_pair_event(events)]
    assert hit.balls == (0, 1)
    v_cue, v_obj = hit.v[0], hit.v[1]
    n = (obj - hit.r[0]) / np.linalg.norm(obj - hit.r[0])
    assert np.degrees(math.atan2(v_obj[1], v_obj[0])) == pytest.approx(
        np.degrees(math.atan2(n[1], n[0])), abs=CUT_ANGLE_TOL_DEG
    )
    if cut_deg > 0:
        cos = np.dot(v_cue, v_obj) / (np.linalg.norm(v_cue) * np.linalg.norm(v_obj))
        assert abs(cos) < 1e-6
    else:
        assert np.linalg.norm(v_cue) < 1e-6  # full-ball stun: the cue ball stops dead


def test_rolling_cue_ball_follows_the_30_degree_rule():
    """Rolling at impact: the cue ball ends up along 5/7 v_after + 2/7 v_before."""
    p = big_table()
    cue = np.array([0.5, 1.5])
    obj = np.array([2.0, 1.5 + R])  # half-ball hit, long after the cue ball rolls
    events = trace(table(cue, obj), 0.0, 2.0, p)
    i = _first_pair_event(events)
    hit = events[i]
    # Velocity just before the impact: the rolling ball decelerated from its last event.
    dt = hit.time - events[i - 1].time
    v_before = events[i - 1].v[0] - 0.01 * 9.807 * dt * np.array([1.0, 0.0])
    v_after = hit.v[0]
    expected = 5 / 7 * v_after + 2 / 7 * v_before
    rolls = next(e for e in events[i + 1 :] if e.kind == "transition" and e.balls == (0,))
    assert rolls.mode[0] == sim.ROLLING
    got = rolls.v[0]
    assert math.degrees(math.atan2(got[1], got[0])) == pytest.approx(
        math.degrees(math.atan2(expected[1], expected[0])), abs=CUT_ANGLE_TOL_DEG
    )
    # Half-ball hit: the cue ball deflects about 30 degrees (the 30-degree rule).
    deflection = abs(math.degrees(math.atan2(got[1], got[0])))
    assert 27.0 < deflection < 35.0


@pytest.mark.parametrize("friction", [0.0, 0.2])
def test_cushion_scales_normal_and_keeps_or_rubs_parallel(friction):
    p = big_table(cushion_friction=friction)
    e_c = 0.866
    angle = math.radians(-40.0)  # towards the rail y = 0
    events = trace(table((1.0, R + 0.0005)), angle, 2.0, p)
    hit_i = next(i for i, e in enumerate(events) if e.kind == "wall")
    hit = events[hit_i]
    assert hit.wall == 0
    before = trace(table((1.0, R + 0.0005)), angle, 2.0, p)[hit_i - 1] if hit_i else None
    v_in = np.array([math.cos(angle), math.sin(angle)]) * 2.0
    if before is not None:
        dt = hit.time - before.time
        v_in = before.v[0] - 0.2 * 9.807 * dt * before.u[0] / np.linalg.norm(before.u[0])
    else:
        v_in = v_in - 0.2 * 9.807 * hit.time * v_in / np.linalg.norm(v_in)
    v_out = hit.v[0]
    assert v_out[1] == pytest.approx(-e_c * v_in[1], abs=SPEED_TOL)
    if friction == 0.0:
        assert v_out[0] == pytest.approx(v_in[0], abs=SPEED_TOL)
    else:
        rub = friction * (1 + e_c) * abs(v_in[1])
        assert v_out[0] == pytest.approx(v_in[0] - rub, abs=SPEED_TOL)


def test_pocket_takes_a_ball_unless_too_fast():
    p = Params()
    start = (0.4, 0.4)
    to_corner = math.atan2(-0.4, -0.4)
    out = physics.simulate(table(start), [to_corner, to_corner], [2.0, 7.5], p)
    assert out.pocket[0, 0] == 0 and np.isnan(out.final[0, 0]).all()
    # 7.5 m/s at the drop line is over v_sink: it rattles out of pocket 0 (and may drop later).
    assert out.pocket[1, 0] != 0
    events = trace(table(start), to_corner, 7.5, p)
    drop = next(e for e in events if e.kind == "wall" and e.wall == sim.N_LINES + 0)
    assert drop.mode[0] != sim.GONE


def test_side_pocket_and_its_jaw():
    p = Params()
    L = p.table.length
    straight = physics.simulate(table((L / 2, 0.4)), [-math.pi / 2], [2.0], p)
    assert straight.pocket[0, 0] == 1
    # Aimed 4 mm inside the jaw: the ball's edge catches the jaw point and stays on the table.
    jaw_x = L / 2 - p.table.side_mouth / 2
    events = trace(table((jaw_x + 0.004, 0.4)), -math.pi / 2, 2.0, p)
    assert any(e.kind == "wall" and e.wall >= 10 for e in events)
    assert events[-1].pocket[0] == -1


@pytest.mark.parametrize("seed", [0, 1])
def test_no_overlap_no_tunnelling_energy_never_rises(seed):
    p = Params()
    rng = np.random.default_rng(seed)
    balls = random_layout(p, rng, 16)
    L, W = p.table.length, p.table.width
    for angle, speed in [(rng.uniform(0, 2 * math.pi), 8.0), (rng.uniform(0, 2 * math.pi), 4.0)]:
        events = trace(balls, angle, speed, p)
        e_prev = math.inf
        for ev in events:
            on = ev.mode != sim.GONE
            pts = ev.r[on]
            d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
            d[np.diag_indices(len(pts))] = np.inf
            assert d.min() >= 2 * R - OVERLAP_TOL, f"overlap at t={ev.time}"
            # On the table, or inside a pocket mouth past the cushion line (never through a rail).
            assert (pts[:, 0] >= -R).all() and (pts[:, 0] <= L + R).all()
            assert (pts[:, 1] >= -R).all() and (pts[:, 1] <= W + R).all()
            e_now = energy(ev, p)
            assert e_now <= e_prev + ENERGY_TOL
            e_prev = e_now


def test_batch_equals_one_at_a_time():
    p = Params()
    balls = random_layout(p, np.random.default_rng(3), 8)
    angles = np.linspace(0, 2 * math.pi, 5, endpoint=False)
    speeds = np.array([1.0, 2.5, 4.0, 6.0, 2.0])
    batch = physics.simulate(balls, angles, speeds, p)
    for i in range(len(angles)):
        one = physics.simulate(balls, angles[i : i + 1], speeds[i : i + 1], p)
        np.testing.assert_allclose(one.final[0], batch.final[i], atol=1e-12, equal_nan=True)
        assert one.first_contact[0] == batch.first_contact[i]
        assert (one.pocket[0] == batch.pocket[i]).all()


def test_paths_sampled_every_time_step_and_end_at_rest():
    p = big_table()
    out = physics.simulate(table((0.5, 1.5), (2.0, 1.5)), [0.0], [2.0], p, paths=True)
    path = out.paths[0]
    assert path.shape[1:] == (16, 2)
    np.testing.assert_allclose(path[0, 0], (0.5, 1.5))
    np.testing.assert_allclose(path[-1, :2], out.final[0, :2], atol=POSITION_TOL)
    step = np.linalg.norm(np.diff(path[:, 0], axis=0), axis=1)
    assert step.max() <= 2.0 * p.physics.time_step + 1e-9  # never faster than the launch speed



# Pressed contacts: an impulse model repeats them without end (a ball sliding along a held one,
# one wedged between two, a pair pressed by friction). This state, taken from a shot after a
# break, is a ball sliding along one that stopped: it took the old kernel 567 events to rest.
PRESSED_EVENTS_MAX = 200
DATA = Path(__file__).with_name("data")


def test_a_ball_sliding_along_a_held_one_comes_to_rest():
    d = np.load(DATA / "graze_held_ball.npz")
    events = trace_from(d["r"], d["v"], d["u"], d["mode"], max_events=PRESSED_EVENTS_MAX + 1)
    assert len(events) <= PRESSED_EVENTS_MAX
    e_prev = math.inf
    for ev in events:
        pts = ev.r[ev.mode != sim.GONE]
        gaps = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts))
        assert gaps.min() >= 2 * R - OVERLAP_TOL
        e_now = energy(ev)
        assert e_now <= e_prev + ENERGY_TOL
        e_prev = e_now


def test_a_batch_split_over_cores_equals_one_queue(monkeypatch):
    from physics import simulator

    monkeypatch.setenv("POOLBOT_SIM_DEVICES", "2")
    if simulator.split_devices() < 2:
        pytest.skip("one CPU device: nothing to split over")
    balls = random_layout(Params(), np.random.default_rng(5), 12)
    angles = np.linspace(0, 2 * math.pi, simulator.SPLIT_MIN + 3, endpoint=False)
    speeds = np.resize([1.0, 2.5, 4.5], len(angles))
    split = physics.simulate(balls, angles, speeds, Params())
    monkeypatch.setenv("POOLBOT_SIM_DEVICES", "1")
    whole = physics.simulate(balls, angles, speeds, Params())
    for name in ("pocket", "first_contact", "cushion_after_contact", "events"):
        np.testing.assert_array_equal(getattr(split, name), getattr(whole, name), err_msg=name)
    # The realistic model's transcendental functions may round differently in another batch
    # shape (a last-bit difference, ~1e-14 m after a shot): equal to rounding, not to the bit.
    for name in ("final", "rest_time"):
        np.testing.assert_allclose(getattr(split, name), getattr(whole, name), rtol=0,
                                   atol=SPLIT_TOL, err_msg=name)  # fmt: skip


@pytest.mark.parametrize("count", [24, 130])  # the small queue; the large one (split on 2 cores)
def test_shots_from_a_stack_of_tables_equal_one_call_per_table(count):
    """The planner's noisy samples over several table states are one batch (``table_of``): each
    shot's outcome is the one it has when its table is simulated alone."""
    from physics import simulator

    rng = np.random.default_rng(11)
    tables = np.stack([random_layout(Params(), rng, n) for n in (15, 6, 9)])
    angles = np.linspace(0, 2 * math.pi, count, endpoint=False)
    speeds = np.resize([1.0, 2.5, 4.5], count)
    table_of = np.arange(count) % len(tables)
    stacked = physics.simulate(tables, angles, speeds, Params(), table_of=table_of)
    for t in range(len(tables)):
        alone = physics.simulate(tables[t], angles[table_of == t], speeds[table_of == t], Params())
        for name in ("pocket", "first_contact", "cushion_after_contact", "events"):
            np.testing.assert_array_equal(getattr(stacked, name)[table_of == t],
                                          getattr(alone, name), err_msg=name)  # fmt: skip
        for name in ("final", "rest_time"):
            np.testing.assert_allclose(getattr(stacked, name)[table_of == t],
                                       getattr(alone, name), rtol=0, atol=SPLIT_TOL,
                                       err_msg=name)  # fmt: skip
    assert len(tables) <= simulator.TABLES


def test_a_stack_of_tables_is_checked():
    from physics.errors import BadInput

    tables = np.stack([random_layout(Params(), np.random.default_rng(1), 4)] * 2)
    with pytest.raises(BadInput, match="table_of"):
        physics.simulate(tables, [0.0, 1.0], [1.0, 1.0], Params(), table_of=[0, 2])
    with pytest.raises(BadInput, match="shape"):
        physics.simulate(tables, [0.0, 1.0], [1.0, 1.0], Params())  # no table_of
    with pytest.raises(BadInput, match="one table state"):
        physics.simulate(tables, [0.0], [1.0], Params(), paths=True, table_of=[1])
