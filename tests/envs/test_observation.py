"""The observation builders on hand-computed numbers, with scales that are not 1 (so that a
scale multiplied where it should divide, or left out, shows), and the spec of each."""

from __future__ import annotations

import math

import torch

from embodyrl.envs.config import ObservationScales
from embodyrl.envs.description import BODY_DESC_DIM, JOINT_DESC_DIM
from embodyrl.envs.observation import body_state, joint_state, observation_spec, privileged

SCALES = ObservationScales(joint_pos=2.0, joint_vel=0.05, ang_vel=0.25, lin_vel=4.0)
KIN = {
    "q": torch.tensor([[1.0, 0.0], [0.5, -1.0]]),  # two envs, two joints
    "qdot": torch.tensor([[10.0, -20.0], [0.0, 4.0]]),
    "ang_vel": torch.tensor([[1.0, 2.0, 3.0], [-4.0, 0.0, 0.0]]),
    "projected_gravity": torch.tensor([[0.0, 0.0, -1.0], [0.6, 0.0, -0.8]]),
    "lin_vel": torch.tensor([[0.5, -0.25, 0.0], [0.0, 0.0, 1.0]]),
    "height": torch.tensor([0.3, 0.25]),
}


def test_joint_state_is_scaled_offset_scaled_speed_and_the_previous_action():
    nominal = torch.tensor([0.5, 0.5])
    prev = torch.tensor([[0.1, 0.2], [0.3, 0.4]])
    got = joint_state(KIN, nominal, prev, SCALES)
    # (q - 0.5) x 2 ; qdot x 0.05 ; previous action
    want = torch.tensor(
        [
            [[1.0, 0.5, 0.1], [-1.0, -1.0, 0.2]],
            [[0.0, 0.0, 0.3], [-3.0, 0.2, 0.4]],
        ]
    )
    torch.testing.assert_close(got, want)


def test_body_state_is_scaled_rates_scaled_command_and_gravity():
    command = torch.tensor([[0.5, -0.5, 1.0], [0.0, 0.0, 0.0]])
    command_scale = torch.tensor([2.0, 2.0, 0.25])
    got = body_state(KIN, command, command_scale, SCALES)
    want = torch.tensor(
        [
            [0.25, 0.5, 0.75, 1.0, -1.0, 0.25, 0.0, 0.0, -1.0],
            [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.0, -0.8],
        ]
    )
    torch.testing.assert_close(got, want)


def test_privileged_is_scaled_velocity_height_contacts_and_the_heading_drift():
    contact = torch.tensor([[True, False, True, False], [False, False, False, True]])
    plain = privileged(KIN, contact, SCALES)
    want = torch.tensor(
        [
            [2.0, -1.0, 0.0, 0.3, 1.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 4.0, 0.25, 0.0, 0.0, 0.0, 1.0],
        ]
    )
    assert plain.dtype == torch.float32
    torch.testing.assert_close(plain, want)
    drift = torch.tensor([math.pi / 2, 0.0])  # sin e, 1 - cos e: (1, 1) and (0, 0)
    with_heading = privileged(KIN, contact, SCALES, heading_error=drift)
    heading = torch.tensor([[1.0, 1.0], [0.0, 0.0]])
    torch.testing.assert_close(with_heading, torch.cat([want, heading], dim=-1))


def test_the_spec_of_each_observation():
    spec = observation_spec(3, 12, 4, ["tracking_xy", "torques"])
    shapes = {
        "joint_state": (3, 12, 3),
        "body_state": (3, 9),
        "privileged": (3, 8),  # lin_vel (3), height, 4 contacts
        "command": (3, 3),
        ("embodiment", "joint_description"): (3, 12, JOINT_DESC_DIM),
        ("embodiment", "body_description"): (3, BODY_DESC_DIM),
        ("reward_terms", "torques"): (3, 1),
    }
    for key, shape in shapes.items():
        assert spec[key].shape == shape and spec[key].dtype == torch.float32, key
    assert spec["foot_contact"].shape == (3, 4) and spec["foot_contact"].dtype == torch.bool
    assert spec["foot_contact"].space.n == spec["blowup"].space.n == 2  # True or False
    assert spec["step_count"].dtype == torch.long and spec["step_count"].shape == (3, 1)
    assert spec["blowup"].shape == (3, 1) and spec["blowup"].dtype == torch.bool
    assert spec["embodiment"].shape == spec["reward_terms"].shape == spec.shape == (3,)
    assert set(spec["reward_terms"].keys()) == {"tracking_xy", "torques"}
    wider = observation_spec(3, 12, 4, [], privileged_heading=True)
    assert wider["privileged"].shape == (3, 10)  # + sin e, 1 - cos e
