"""The table-state file: each refusal names its problem with a hint; hanging balls are valid."""

import math

import numpy as np
import pytest

from physics import table_state
from physics.errors import BadInput
from physics.params import Params

P = Params()
R, L, W = P.ball.radius, P.table.length, P.table.width


def text(*balls):
    rows = [f"{x}, {y}" for x, y in balls] + ["nan, nan"] * (16 - len(balls))
    return "\n".join(rows) + "\n"


def refusal(source: str) -> BadInput:
    with pytest.raises(BadInput) as e:
        table_state.parse(source, P)
    assert e.value.hint
    return e.value


def test_round_trip_keeps_every_ball():
    balls = table_state.parse(text((0.5, 0.5), (1.0, 0.4), (1.5, 0.2)), P)
    again = table_state.parse(table_state.format_state(balls), P)
    np.testing.assert_allclose(again[:3], balls[:3], atol=1e-6)
    assert np.isnan(again[3:]).all()


def test_refusals_name_the_problem():
    assert "line" in refusal("0.5, 0.5\n").detail  # wrong line count
    assert "line 2" in refusal(text((0.5, 0.5), ("abc", 0.3))).detail.lower()
    assert "no cue ball" in refusal(text(("nan", "nan"), (0.5, 0.5))).detail
    assert "off the table" in refusal(text((0.5, 0.5), (2.5, 0.3))).detail
    assert "overlap" in refusal(text((0.5, 0.5), (0.5 + R, 0.5))).detail
    assert "no balls" in refusal(text()).detail
    # Behind the side pocket's drop line (side_depth behind the rail line): fallen in.
    assert "drop line of pocket 1" in refusal(text((0.5, 0.5), (L / 2, -0.02))).detail


def test_a_ball_hanging_in_a_mouth_is_on_the_table():
    # Side pocket: past the cushion line, between the jaws, in front of the rail line.
    assert table_state.in_mouth(L / 2, R / 2, P)
    table_state.parse(text((0.5, 0.5), (L / 2, R / 2)), P)
    # Corner pocket 0: in front of the drop line x + y = w_c / sqrt(2), clear of both jaws.
    c = P.table.corner_mouth / math.sqrt(2)
    assert table_state.in_mouth(0.045, 0.026, P) and 0.045 + 0.026 >= c
    # Past the cushion line beside the mouth it is in the rail, and on a jaw it overlaps it.
    assert not table_state.in_mouth(1.0, R / 2, P)
    assert not table_state.in_mouth(L / 2 - P.table.side_mouth / 2, R / 2, P)
    assert "off the table" in refusal(text((0.5, 0.5), (1.0, R / 2))).detail
