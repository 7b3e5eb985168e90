"""The collection grid: each (embodiment, leg) pair equally often, one leg restricted, 8:2 split."""

import pytest

from embodyrl.data.grid import CollectionGrid, is_validation, split_trajectories
from embodyrl.robots.go2.constants import LEG_NAMES


def test_default_grid_is_the_papers_36_embodiments_evenly_spanning_the_ranges():
    grid = CollectionGrid()
    assert grid.joint_limit_scales == (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
    assert grid.trunk_mass_offsets == (-3.0, -1.0, 1.0, 3.0, 5.0, 7.0)
    assert grid.num_embodiments == 36


@pytest.mark.parametrize("start", [0, 7, 144])
def test_any_144_consecutive_trajectories_hold_each_pair_once(start):
    grid = CollectionGrid()
    pairs = [grid.assignment(k) for k in range(start, start + 144)]
    assert len(set(pairs)) == 144


def test_the_first_36_restrict_every_leg_equally_and_cover_every_embodiment():
    grid = CollectionGrid()
    rows = [grid.assignment(k) for k in range(36)]
    assert {(s, m) for s, m, _ in rows} == {
        (s, m) for s in grid.joint_limit_scales for m in grid.trunk_mass_offsets
    }
    assert [sum(g == leg for _, _, g in rows) for leg in LEG_NAMES] == [9, 9, 9, 9]


def test_term_values_restrict_exactly_the_assigned_leg():
    grid = CollectionGrid()
    values = grid.term_values(range(8))
    for k in range(8):
        scale, mass, leg = grid.assignment(k)
        per_leg = {g: values["joint_limit_scale"][g][k] for g in LEG_NAMES}
        assert per_leg[leg] == scale
        assert all(v == 1.0 for g, v in per_leg.items() if g != leg)
        assert values["trunk_mass_offset"][k] == mass


def test_split_is_8_to_2_disjoint_and_spread_over_embodiments():
    split = split_trajectories(180, 0.2)
    assert len(split["val"]) == 36 and len(split["train"]) == 144
    assert not set(split["val"]) & set(split["train"])
    grid = CollectionGrid()
    assert {grid.assignment(k)[:2] for k in split["val"]} == {
        grid.assignment(k)[:2] for k in range(36)
    }


def test_bad_grid_values_are_named():
    with pytest.raises(ValueError, match="scale 1.5 lies outside"):
        CollectionGrid(joint_limit_scales=[0.2, 1.5])
    with pytest.raises(ValueError, match="unknown leg 'XX'"):
        CollectionGrid(legs=["FL", "XX"])
    with pytest.raises(ValueError, match="val_fraction 1.0"):
        is_validation(3, 1.0)
