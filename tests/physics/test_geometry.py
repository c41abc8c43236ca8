"""The one table geometry: a 9 ft table (2.54 × 1.27 m) flows through the simulator, position
play, the table-state checks, the robot's reach, the firmware config and the dashboard's
description, and no module of physics/ or web/ writes the default table's size."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

import physics
from firmware.host import config_from_params
from physics import position, robot, table_state
from physics.errors import BadInput
from physics.geometry import describe, table_geometry
from physics.params import Params
from physics.sim import make_consts
from physics.trace import trace

NINE_FOOT = Params().with_values({"table": {"length": 2.54, "width": 1.27}})
L9, W9 = 2.54, 1.27
R = 0.0286
EXACT = 1e-12  # m: derived positions are plain arithmetic
POSITION_TOL = 1e-6  # m: simulated event positions (float64 root finding)
ROOT = Path(__file__).resolve().parents[2]


def table(*centres):
    balls = np.full((16, 2), np.nan)
    for i, c in enumerate(centres):
        balls[i] = c
    return balls


def test_geometry_follows_the_table_size():
    g = table_geometry(NINE_FOOT)
    assert g.pockets[3] == pytest.approx([L9, W9], abs=EXACT)
    assert g.pockets[1] == pytest.approx([L9 / 2, 0.0], abs=EXACT)
    c = 0.1 / math.sqrt(2)
    assert g.jaws[7] == pytest.approx([L9 - c, W9], abs=EXACT)
    assert g.line_o[1] == pytest.approx(-(L9 - R), abs=EXACT)
    assert g.x_range == (0.0, L9) and g.y_range == (0.0, W9)
    assert g.park_positions == ((0.0, 0.0), (L9, W9))


def test_simulator_uses_the_nine_foot_cushions_and_pockets():
    k = make_consts(NINE_FOOT)
    assert float(k.L) == L9 and float(k.W) == W9
    # Along +x at mid-width: the first cushion is the short rail x = L - R of the big table.
    events = trace(table((0.5, W9 / 2)), 0.0, 2.0, NINE_FOOT)
    wall = next(e for e in events if e.kind == "wall")
    assert wall.wall == 1 and wall.r[0, 0] == pytest.approx(L9 - R, abs=POSITION_TOL)
    # Straight at the far corner: pocket 3 of the big table takes it.
    start = np.array([L9 - 0.4, W9 - 0.4])
    out = physics.simulate(table(start), [math.pi / 4], [1.5], NINE_FOOT)
    assert out.pocket[0, 0] == 3


def test_position_table_state_and_reach_use_the_nine_foot_table():
    aims, _, _, present = position.pocket_aims(NINE_FOOT)
    c = 0.1 / math.sqrt(2)
    assert aims[3] == pytest.approx([L9 - c / 2, W9 - c / 2], abs=EXACT) and present.all()
    far = (2.3, 1.1)  # on the 9 ft cloth, off the default table
    table_state.validate(table(far), NINE_FOOT)
    with pytest.raises(BadInput, match="off the table"):
        table_state.validate(table(far), Params())
    # 4 mm from the corner point along the diagonal: behind the drop line (w_c/2 + depth back).
    assert table_state.in_pocket(L9 - 0.004, W9 - 0.004, NINE_FOOT) == 3
    assert table_state.in_pocket(L9 - 0.004, W9 - 0.004, Params()) == -1
    tip = np.array([[2.5, 1.2]])
    assert robot.reachable(tip, NINE_FOOT).all() and not robot.reachable(tip, Params()).any()
    config = config_from_params(NINE_FOOT)
    assert config.x_range == (0.0, L9) and config.park_positions[1] == (L9, W9)


def test_the_dashboard_is_served_the_derived_geometry():
    d = describe(NINE_FOOT)
    assert d["length"] == L9 and d["pockets"][3] == [L9, W9]
    assert d["striker_length"] == NINE_FOOT.machine.striker_length


def test_mouth_tests_agree_with_the_jaws_and_the_drop_line():
    g = table_geometry(Params())
    jaw_a, jaw_b = g.jaws[0], g.jaws[1]  # pocket 0
    middle = (jaw_a + jaw_b) / 2  # on the mouth line, between the jaws
    out = g.aim_normals[0]  # into the pocket
    depth = Params().table.corner_depth
    for behind in (-0.002, 0.002, depth - 0.002):  # in front of the drop line: in the mouth
        r = middle + behind * out
        assert g.in_mouth(*r) and g.in_pocket(*r) == -1
    beyond = middle + (depth + 0.002) * out
    assert g.in_pocket(*beyond) == 0 and not g.in_mouth(*beyond)


def test_explicit_machine_limits_override_the_derived_ones():
    p = NINE_FOOT.with_values({"machine": {"x_range": [0.1, 2.0]}})
    g = table_geometry(p)
    assert g.x_range == (0.1, 2.0) and g.y_range == (0.0, W9)


@pytest.mark.parametrize("folder", ["physics", "web"])
def test_no_module_writes_the_default_table_size(folder):
    allowed = {"params.py"}  # where the default is a parameter
    for path in sorted((ROOT / folder).rglob("*")):
        if path.suffix not in (".py", ".js") or path.name in allowed:
            continue
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"1\.848|0\.921", text), f"{path} writes the table size"
