"""Real pocket geometry: facings at an angle, rounded jaw noses, a throat with its drop line
behind the mouth (physics.geometry), in the simulator's events and in the table-state checks."""

import math

import numpy as np
import pytest

from physics import sim, table_state
from physics.errors import BadInput
from physics.geometry import table_geometry
from physics.params import Params
from physics.trace import trace

EXACT = 1e-12  # m: derived geometry is plain arithmetic
POSITION_TOL = 1e-6  # m: simulated contact positions (float64 root finding)
FIRST_FACING = sim.N_LINES + sim.N_DROPS + sim.N_JAWS  # wall code of facing 0
SEED_POCKETS = {"corner_facing_angle": 0.0, "side_facing_angle": 0.0, "corner_jaw_radius": 0.0,
                "side_jaw_radius": 0.0, "corner_depth": 0.0, "side_depth": 0.0}  # fmt: skip


def table(*centres):
    balls = np.full((16, 2), np.nan)
    for i, c in enumerate(centres):
        balls[i] = c
    return balls


def line_distance(point, origin, direction):
    """Distance of ``point`` from the line through ``origin`` along unit ``direction``."""
    d = np.asarray(point) - origin
    return abs(d[0] * direction[1] - d[1] * direction[0])


@pytest.mark.parametrize("pocket", [0, 1, 3, 4])
def test_mouth_geometry_follows_the_parameters(pocket):
    p = Params().with_values({"table": {"corner_facing_angle": 8.0, "side_facing_angle": 12.0,
                                        "corner_jaw_radius": 0.015, "side_jaw_radius": 0.01,
                                        "corner_depth": 0.03, "side_depth": 0.02}})  # fmt: skip
    g = table_geometry(p)
    corner = pocket in (0, 3)
    angle = 8.0 if corner else 12.0
    radius = 0.015 if corner else 0.01
    depth = 0.03 if corner else 0.02
    for q in (2 * pocket, 2 * pocket + 1):
        jaw, f = g.jaws[q], g.facing_dir[q]
        # The facing leaves its jaw point into the pocket, `angle` off the axis, towards it.
        cos = float(np.dot(f, g.aim_normals[pocket]))
        assert math.degrees(math.acos(cos)) == pytest.approx(angle, abs=1e-9)
        axis_gap = lambda r: line_distance(r, g.aims[pocket], g.aim_normals[pocket])  # noqa: E731
        assert axis_gap(jaw + 0.05 * f) < axis_gap(jaw)
        # The nose: a circle of the jaw radius tangent to the rail's nose line and the facing.
        centre = g.jaw_centres[q]
        assert g.jaw_radii[q] == radius
        on_long_rail = min(abs(jaw[1]), abs(jaw[1] - g.width)) < EXACT
        rail_dir = np.array([1.0, 0.0]) if on_long_rail else np.array([0.0, 1.0])
        assert line_distance(centre, jaw, rail_dir) == pytest.approx(radius, abs=EXACT)
        assert line_distance(centre, jaw, f) == pytest.approx(radius, abs=EXACT)
        # The ball centre's contact line is R inside the facing, towards the throat.
        inside = jaw + 0.03 * f + g.radius * g.facing_n[q]
        assert np.dot(g.facing_n[q], inside) - g.facing_o[q] == pytest.approx(0.0, abs=EXACT)
    # The drop line lies `depth` behind the mouth line, along the axis.
    back = g.aims[pocket] + depth * g.aim_normals[pocket]
    assert np.dot(g.drop_n[pocket], back) - g.drop_o[pocket] == pytest.approx(0.0, abs=EXACT)


def test_zero_facing_parameters_are_the_seed_pocket():
    g = table_geometry(Params().with_values({"table": SEED_POCKETS}))
    np.testing.assert_allclose(g.jaw_centres, g.jaws, atol=EXACT)
    assert g.corner_gap == pytest.approx(g.corner_cut, abs=EXACT)
    assert g.side_gap == pytest.approx(g.side_half, abs=EXACT)
    # Drop lines on the mouth lines: the corner's 45° cut, the side's rail line.
    assert g.drop_o[0] == pytest.approx(g.corner_cut / math.sqrt(2), abs=EXACT)
    assert g.drop_o[1] == pytest.approx(0.0, abs=EXACT)


def test_a_ball_resting_in_the_jaws_is_a_table_state():
    # The state of the issue, refused before the throat had its depth.
    balls = table((0.5, 0.5))
    balls[7] = (0.0139, 0.0197)
    table_state.validate(balls)
    assert table_state.in_mouth(0.0139, 0.0197, Params())
    # On the seed's pocket (gone on the mouth line) the same centre has fallen in.
    with pytest.raises(BadInput, match="drop line of pocket 0"):
        table_state.validate(balls, Params().with_values({"table": SEED_POCKETS}))
    # Pressed into a facing it overlaps the cushion: not a table state.
    g = table_geometry(Params())
    q = 0
    into = g.jaws[q] + 0.03 * g.facing_dir[q] + 0.5 * g.radius * g.facing_n[q]
    assert not table_state.in_mouth(*into, Params()) and table_state.in_pocket(*into, Params()) < 0


@pytest.mark.parametrize("model", ["realistic", "seed"])
def test_straight_in_balls_drop_at_the_back_of_the_throat(model):
    p = Params().with_values({"physics": {"model": model}})
    g = table_geometry(p)
    L = p.table.length
    events = trace(table((L / 2, 0.4)), -math.pi / 2, 2.0, p)
    assert events[-1].pocket[0] == 1
    drop = next(e for e in events if e.kind == "wall" and e.wall == sim.N_LINES + 1)
    assert drop.r[0, 1] == pytest.approx(-p.table.side_depth, abs=POSITION_TOL)
    assert not any(e.wall >= sim.N_LINES + sim.N_DROPS for e in events if e.kind == "wall")
    events = trace(table((0.4, 0.4)), -0.75 * math.pi, 2.0, p)
    assert events[-1].pocket[0] == 0
    drop = next(e for e in events if e.kind == "wall" and e.wall == sim.N_LINES + 0)
    depth = np.dot(drop.r[0] - g.aims[0], g.aim_normals[0])
    assert depth == pytest.approx(p.table.corner_depth, abs=POSITION_TOL)


# Into the side pocket 1 from the left at a shallow angle, aimed at the far half of the mouth:
# (model, degrees below the rail, aim past the mouth's middle (m), speed (m/s)).
FACING_SHOTS = [("realistic", 35.0, 0.03, 1.0), ("seed", 35.0, 0.03, 4.0)]


def side_entry(p, degrees, past_middle, speed):
    L = p.table.length
    start = (L / 2 + past_middle - 0.3 / math.tan(math.radians(degrees)), 0.3)
    return trace(table(start), -math.radians(degrees), speed, p)


@pytest.mark.parametrize(("model", "degrees", "past", "speed"), FACING_SHOTS)
def test_a_ball_meeting_a_facing_rebounds_off_it_and_rattles_out(model, degrees, past, speed):
    p = Params().with_values({"physics": {"model": model}})
    g = table_geometry(p)
    events = side_entry(p, degrees, past, speed)
    hits = [e for e in events if e.kind == "wall" and e.wall >= FIRST_FACING]
    assert hits, "the ball never met a facing"
    hit = hits[0]
    q = hit.wall - FIRST_FACING
    assert q in (2, 3)  # a facing of pocket 1
    r = hit.r[0]
    # It touched on the contact line (R inside the facing), within the facing's extent, and
    # left it moving away from it.
    assert np.dot(g.facing_n[q], r) - g.facing_o[q] == pytest.approx(0.0, abs=POSITION_TOL)
    along = np.dot(g.facing_dir[q], r - g.jaws[q])
    assert g.facing_span[q, 0] <= along <= g.facing_span[q, 1]
    assert np.dot(g.facing_n[q], hit.v[0]) > 0
    assert events[-1].pocket[0] != 1 and events[-1].mode[0] != sim.GONE


def test_the_same_line_drops_slow_and_rattles_out_fast():
    p = Params()  # the realistic model
    assert side_entry(p, 40.0, 0.03, 1.0)[-1].pocket[0] == 1
    assert side_entry(p, 40.0, 0.03, 4.0)[-1].pocket[0] == -1


CIRCLE_TOL = 0.002  # m: pooltool's pocket circle against poolbot's drop line, over the throat


@pytest.mark.parametrize("kind", ["corner", "side"])
def test_the_pooltool_pocket_circle_straddles_the_drop_line(kind):
    from physics import pooltool_ref

    t = Params().table
    mouth, depth = getattr(t, f"{kind}_mouth"), getattr(t, f"{kind}_depth")
    half = pooltool_ref.throat_half_width(mouth, getattr(t, f"{kind}_facing_angle"), depth,
                                          Params().ball.radius)  # fmt: skip
    radius = mouth
    behind = pooltool_ref.pocket_offset(half, radius)
    in_front_on_axis = radius - behind
    behind_at_edge = behind - math.sqrt(radius**2 - half**2)
    assert in_front_on_axis == pytest.approx(behind_at_edge, abs=EXACT)
    assert 0 < in_front_on_axis < CIRCLE_TOL


def test_pooltools_own_pockets_are_a_poolbot_table():
    from physics.bench import POOLTOOL_POCKETS

    g = table_geometry(Params().with_values({"table": POOLTOOL_POCKETS}))
    assert g.mouths[0] == 0.118 and g.mouths[1] == 0.137
    assert g.jaw_radii[0] == 0.02095 and g.jaw_radii[2] == 0.00795
