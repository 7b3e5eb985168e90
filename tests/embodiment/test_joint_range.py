"""``scaled_joint_range`` on hand-computed numbers: lim' = f * lim + (1 - f) * q_home."""

import torch

from embodyrl.embodiment import scaled_joint_range


def test_scaled_ranges_shrink_toward_home_by_hand():
    full = torch.tensor([[-1.0, 2.0], [0.0, 1.0]])  # two joints, homes 0.5 and 0.8
    home = torch.tensor([0.5, 0.8])
    scale = torch.tensor([[1.0, 1.0], [0.3, 0.5], [0.0, 0.0]])  # three envs
    got = scaled_joint_range(full, home, scale)
    # f = 0.3: 0.3 * -1 + 0.7 * 0.5 = 0.05 and 0.3 * 2 + 0.35 = 0.95;
    # f = 0.5: 0.5 * 0 + 0.5 * 0.8 = 0.4 and 0.5 * 1 + 0.4 = 0.9; f = 0 locks at home
    want = torch.tensor(
        [
            [[-1.0, 2.0], [0.0, 1.0]],
            [[0.05, 0.95], [0.4, 0.9]],
            [[0.5, 0.5], [0.8, 0.8]],
        ]
    )
    assert got.shape == (3, 2, 2)
    torch.testing.assert_close(got, want)
