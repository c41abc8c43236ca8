"""Table layouts: the rack, seeded random tables, free spots and re-spotting (physics.layouts)."""

import numpy as np
import pytest

from physics import layouts, table_state
from physics.params import Params

P = Params()
R = P.ball.radius
EXACT = 1e-9  # m: rack spots are plain geometry


def gaps(balls):
    on = balls[~np.isnan(balls[:, 0])]
    d = np.linalg.norm(on[:, None] - on[None], axis=-1) + np.eye(len(on))
    return d.min() - 2 * R


def test_rack_is_a_valid_triangle_with_the_eight_in_the_middle():
    balls = table_state.validate(layouts.rack(P, np.random.default_rng(3)), P)
    assert not np.isnan(balls).any()
    apex = balls[1:][np.argmin(balls[1:, 0])]
    assert np.allclose(apex, layouts.foot_spot(P), atol=EXACT)
    row3 = balls[np.isclose(balls[:, 0], balls[8, 0])]
    assert len(row3) == 3 and np.isclose(balls[8, 1], P.table.width / 2)
    corners = balls[1:][np.isclose(balls[1:, 0], balls[1:, 0].max())]
    back = [b for b in range(1, 16) if np.isclose(balls[b, 0], balls[1:, 0].max())]
    ends = [b for b in back if np.isclose(abs(balls[b, 1] - P.table.width / 2),
                                          np.abs(corners[:, 1] - P.table.width / 2).max())]
    assert sorted(b < 8 for b in ends) == [False, True]  # one solid, one stripe
    assert gaps(balls[1:]) == pytest.approx(layouts.RACK_GAP, abs=EXACT)
    assert abs(balls[0, 0] - layouts.head_spot(P)[0]) < EXACT
    assert abs(balls[0, 1] - P.table.width / 2) <= layouts.CUE_SPREAD * P.table.width


def test_racks_are_seeded_and_shuffled():
    a, b = layouts.rack(P, np.random.default_rng(1)), layouts.rack(P, np.random.default_rng(1))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, layouts.rack(P, np.random.default_rng(2)))


def test_mid_game_layouts_are_valid_seeded_and_clear_of_the_pockets():
    from physics import position

    a = layouts.mid_game_layout(P, np.random.default_rng(5), 4, 3)
    b = layouts.mid_game_layout(P, np.random.default_rng(5), 4, 3)
    table_state.validate(a, P)
    assert np.array_equal(a, b, equal_nan=True)
    on = ~np.isnan(a[:, 0])
    assert on.sum() == 1 + 4 + 3 + 1 and on[0] and on[8]
    assert on[1:8].sum() == 4 and on[9:].sum() == 3
    assert gaps(a) > layouts.GAP
    aims = position.pocket_aims(P)[0]
    d = np.linalg.norm(a[on][:, None] - aims[None], axis=-1)
    assert d.min() >= layouts.POCKET_CLEARANCE * R


@pytest.mark.parametrize("n", [2, 8, 16])
def test_random_layouts_hold_n_balls_apart_and_off_the_cushions(n):
    a = layouts.random_layout(P, np.random.default_rng(n), n)
    on = ~np.isnan(a[:, 0])
    assert on.sum() == n and on[0]
    assert gaps(a) > layouts.GAP
    xy = a[on]
    assert (xy >= R + layouts.MARGIN).all()
    assert (xy <= [P.table.length - R - layouts.MARGIN, P.table.width - R - layouts.MARGIN]).all()


def test_crowded_layouts_have_touching_balls_and_stay_valid():
    a = layouts.crowded_layout(P, np.random.default_rng(4), 14, touching=0.5)
    table_state.validate(a, P)
    assert (~np.isnan(a[:, 0])).sum() == 14
    assert 0 < gaps(a) <= layouts.TOUCH_GAP[1]


def test_a_layout_of_more_than_sixteen_balls_is_refused():
    with pytest.raises(ValueError, match="1 to 16"):
        layouts.random_layout(P, np.random.default_rng(0), 17)


def test_free_spot_avoids_balls_and_respot_fills_the_pocketed_ball():
    balls = layouts.rack(P, np.random.default_rng(0))
    balls[0] = np.nan
    spot = layouts.free_spot(balls, layouts.foot_spot(P), P)  # the foot spot is taken
    others = balls[~np.isnan(balls[:, 0])]
    assert np.linalg.norm(others - spot, axis=1).min() > 2 * R + layouts.SPOT_CLEARANCE
    back = table_state.validate(layouts.respot_cue(balls, P), P)
    assert np.allclose(back[0], layouts.head_spot(P))  # the head spot is free
    assert np.array_equal(back[1:], balls[1:])
    assert layouts.respot_cue(back, P) is not back  # a copy, and nothing moves
    assert np.array_equal(layouts.respot_cue(back, P), back)


def test_a_full_neighbourhood_has_no_free_spot():
    tiny = P.with_values({"table": {"length": 4.5 * R, "width": 4.5 * R}})
    balls = np.full((16, 2), np.nan)
    balls[1] = (2.25 * R, 2.25 * R)
    with pytest.raises(RuntimeError, match="no free spot"):
        layouts.free_spot(balls, balls[1], tiny)
