"""The game record across successive table states."""

import numpy as np
import pytest

from physics.errors import BadInput
from physics.game import GameRecord


def state(*ids):
    balls = np.full((16, 2), np.nan)
    for k, b in enumerate([0, *ids]):
        balls[b] = (0.2 + 0.1 * k, 0.3)
    return balls


ALL = tuple(range(1, 16))


def without(*gone):
    return state(*[b for b in ALL if b not in gone])


def test_first_legal_pot_on_open_table_assigns_the_group():
    g = GameRecord()
    g.observe(state(*ALL))
    g.observe(without(2), shooter="break")
    assert g.group == "open"  # the table stays open after the break
    g.observe(without(2, 11))
    assert g.group == "stripes"
    assert g.history[-1]["assigned"] == "stripes"


def test_opponent_pot_gives_the_robot_the_other_group():
    g = GameRecord()
    g.observe(state(*ALL))
    g.observe(without(5), shooter="opponent")
    assert g.group == "stripes"


def test_mixed_pot_or_foul_keeps_the_table_open():
    g = GameRecord()
    g.observe(state(*ALL))
    g.observe(without(1, 9))
    assert g.group == "open"
    g.observe(without(1, 9, 3), foul=True)
    assert g.group == "open"


def test_on_the_eight_then_win():
    g = GameRecord(group="solids")
    g.observe(state(1, 8, 9))
    assert not g.on_eight and g.targets() == {1}
    g.observe(state(8, 9))
    assert g.on_eight and g.targets() == {8}
    g.observe(state(9))
    assert g.result == "won"


def test_eight_early_or_with_foul_loses():
    g = GameRecord(group="solids")
    g.observe(state(1, 8, 9))
    g.observe(state(1, 9))
    assert g.result == "lost"
    h = GameRecord(group="solids")
    h.observe(state(8, 9))
    h.observe(state(9), foul=True)
    assert h.result == "lost"


def test_bad_group_or_shooter_is_refused():
    with pytest.raises(BadInput):
        GameRecord(group="spots")
    with pytest.raises(BadInput):
        GameRecord().observe(state(1), shooter="nobody")
