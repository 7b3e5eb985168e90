"""``envs/body.py``: ``Embodiment.go2`` gives the nominal Go2's numbers (the spec sheet's,
typed out here) per env, each env's tensors its own; ``check_field`` names what it refuses."""

from __future__ import annotations

import re

import pytest
import torch

from embodyrl.embodiment import Embodiment
from embodyrl.envs.body import GO2_NOMINAL, check_field


def test_the_nominal_go2_per_env():
    body = Embodiment.go2(3, friction=0.4)
    assert body.batch_size == (3,) and body.kp.device.type == "cpu"
    torch.testing.assert_close(body.trunk_mass, torch.full((3,), 6.921))
    torch.testing.assert_close(body.friction, torch.full((3,), 0.4))
    torch.testing.assert_close(body.gravity, torch.tensor([[0.0, 0.0, -9.81]] * 3))
    hip, thigh, calf = 23.7, 23.7, 45.43  # N m
    torch.testing.assert_close(body.torque_limit, torch.tensor([[hip, thigh, calf] * 4] * 3))
    torch.testing.assert_close(body.velocity_limit, torch.full((3, 12), 30.0))
    torch.testing.assert_close(body.kp, torch.full((3, 12), 20.0))
    torch.testing.assert_close(body.kd, torch.full((3, 12), 0.5))
    assert body.joint_range.shape == (3, 12, 2) and body.nominal.shape == (3, 12)
    # calf range (-2.7227, -0.83776) rad on every leg; home pose hip 0, thigh 0.9, calf -1.8
    calf_range = torch.tensor([-2.7227, -0.83776]).expand(3, 4, 2)
    torch.testing.assert_close(body.joint_range[:, 2::3], calf_range)
    torch.testing.assert_close(body.nominal, torch.tensor([[0.0, 0.9, -1.8] * 4] * 3))
    assert Embodiment.go2(2).friction.tolist() == [1.0, 1.0]  # the default floor


def test_each_env_owns_its_tensors():
    body = Embodiment.go2(2)
    body.trunk_mass[0] += 5.0
    body.joint_range[1, 0, 0] = 0.0
    assert body.trunk_mass[1].item() == GO2_NOMINAL["trunk_mass"].item()
    assert body.joint_range[0, 0, 0].item() == GO2_NOMINAL["joint_range"][0, 0].item() != 0.0
    assert Embodiment.go2(1).trunk_mass.item() == GO2_NOMINAL["trunk_mass"].item()


def test_an_unknown_field_is_named_with_the_known_ones():
    known = "['trunk_mass', 'joint_range', 'nominal', 'torque_limit', 'velocity_limit', 'kp'"
    with pytest.raises(
        ValueError, match=re.escape(f"unknown embodiment field 'mass'; known: {known}")
    ):
        check_field("mass", torch.tensor(1.0))


def test_a_field_is_checked_as_the_float32_the_env_stores():
    """200.000001 in float64 is 200.0 in float32: inside kp's [0, 200]; 200.1 is not."""
    check_field("kp", torch.tensor([200.000001], dtype=torch.float64))
    with pytest.raises(ValueError, match=r"'kp' has value 200.1 outside the allowed range"):
        check_field("kp", torch.tensor([200.1], dtype=torch.float64))


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        (
            "nominal",
            -10.5,
            "embodiment field 'nominal' has value -10.5 outside the allowed range [-10.0, 10.0]",
        ),
        (
            "nominal",
            10.5,
            "embodiment field 'nominal' has value 10.5 outside the allowed range [-10.0, 10.0]",
        ),
        ("joint_range", float("nan"), "embodiment field 'joint_range' has non-finite values"),
    ],
)
def test_joint_positions_must_be_finite_and_not_absurd(name, value, message):
    field = GO2_NOMINAL[name].clone()
    field.view(-1)[0] = value
    with pytest.raises(ValueError, match=re.escape(message)):
        check_field(name, field)


def test_a_range_with_low_above_high_is_refused():
    ranges = GO2_NOMINAL["joint_range"].clone()
    ranges[0] = torch.tensor([0.5, -0.5])  # inside the hip's mechanical range, but inverted
    with pytest.raises(ValueError, match=re.escape("'joint_range' has low > high for some joint")):
        check_field("joint_range", ranges)
    check_field("joint_range", ranges.sort(-1).values)  # put right: accepted


@pytest.mark.parametrize(
    ("joint", "side", "value", "shown"),
    [
        (
            0,
            0,
            -1.2,
            "-1.2000 rad for joint FL_hip lies outside its mechanical range [-1.0472, 1.0472] rad",
        ),
        (
            5,
            1,
            -0.5,
            "-0.5000 rad for joint FR_calf lies outside its mechanical range "
            "[-2.7227, -0.8378] rad",
        ),
    ],
)
def test_each_end_of_a_range_is_checked_against_the_mechanical_one(joint, side, value, shown):
    ranges = GO2_NOMINAL["joint_range"].clone()
    ranges[joint, side] = value
    with pytest.raises(ValueError, match=re.escape(f"embodiment field 'joint_range': {shown}")):
        check_field("joint_range", ranges)


def test_the_mechanical_range_allows_1e_5_rad_of_rounding_and_no_more():
    mech = GO2_NOMINAL["joint_range"]
    slack = torch.tensor([-1e-5, 1e-5])
    check_field("joint_range", mech + slack)  # the very edge of the tolerance: accepted
    for side in (0, 1):
        beyond = (mech + slack).clone()
        beyond[3, side] += 2e-4 * (1 if side else -1)
        with pytest.raises(ValueError, match="FR_hip lies outside its mechanical range"):
            check_field("joint_range", beyond)


def test_the_tensors_are_made_on_the_given_device():
    """The meta device (placement without data) stands in for a GPU here."""
    body = Embodiment.go2(2, friction=0.5, device="meta")
    assert {v.device.type for v in body.values()} == {"meta"}
