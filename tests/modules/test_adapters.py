"""Adapters: shapes, masking, every encoder overfits a tiny dataset, checkpoints, bad input."""

import pytest
import torch

from embodyrl.checkpoint import save_checkpoint
from embodyrl.keys import EST_BODY_DESCRIPTION, EST_JOINT_LATENT, EST_JOINT_PARAMS
from embodyrl.modules.adapters import (
    ENCODERS,
    AdapterConfig,
    adapter_state,
    load_adapter,
    make_adapter,
)

J, T = 12, 6
SMALL = {"window": T, "embed_dim": 16, "joint_layers": 1, "heads": 2, "head_hidden": 16}


def _history(batch=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    history = torch.randn(batch, J, T, 8, generator=g)
    valid = torch.randint(1, T + 1, (batch,), generator=g)  # newest `valid` steps exist
    mask = torch.arange(T).flip(0)[None] < valid[:, None]
    return history * mask[:, None, :, None], mask


@pytest.mark.parametrize("representation", ["explicit", "latent"])
@pytest.mark.parametrize("encoder", ENCODERS)
def test_shapes_keys_and_units(representation, encoder):
    adapter = make_adapter(AdapterConfig(representation, encoder, latent_dim=10, **SMALL))
    history, mask = _history()
    out = adapter(history=history, history_mask=mask)
    joint_key = EST_JOINT_PARAMS if representation == "explicit" else EST_JOINT_LATENT
    width = 4 if representation == "explicit" else 10
    joint, body = out[0], out[1]
    assert joint.shape == (8, J, width) and body.shape == (8, 1)
    assert adapter.out_keys == [joint_key, EST_BODY_DESCRIPTION]
    # estimates are the normalised output mapped back with the target statistics
    net = adapter.module
    net.set_target_stats(torch.randn(50, J, width) * 3 + 1, torch.randn(50, 1) * 2 - 1)
    norm_joint, norm_body = net.normalised(history, mask)
    est_joint, est_body = net(history, mask)
    torch.testing.assert_close(est_joint, norm_joint * net.joint_std + net.joint_mean)
    torch.testing.assert_close(est_body, norm_body * net.body_std + net.body_mean)


@pytest.mark.parametrize("encoder", ENCODERS)
def test_padded_steps_do_not_change_the_estimate(encoder):
    net = make_adapter(AdapterConfig("explicit", encoder, **SMALL)).module.eval()
    history, mask = _history()
    garbage = history + 100.0 * torch.randn_like(history) * ~mask[:, None, :, None]
    for a, b in zip(net(history, mask), net(garbage, mask), strict=True):
        torch.testing.assert_close(a, b)


@pytest.mark.parametrize("encoder", ENCODERS)
def test_each_encoder_overfits_a_tiny_dataset(encoder):
    torch.manual_seed(0)
    net = make_adapter(AdapterConfig("explicit", encoder, **{**SMALL, "embed_dim": 32})).module
    history, mask = _history(batch=16, seed=1)
    joint, body = torch.randn(16, J, 4), torch.randn(16, 1)
    optimizer = torch.optim.Adam(net.parameters(), lr=3e-3)

    def loss():
        pj, pb = net.normalised(history, mask)
        return (pj - joint).pow(2).mean() + (pb - body).pow(2).mean()

    first = loss().item()
    for _ in range(160):  # 10x is reached after ~110 steps for every encoder
        optimizer.zero_grad()
        value = loss()
        value.backward()
        optimizer.step()
    assert loss().item() < first / 10, f"{encoder}: {first:.3f} -> {loss().item():.3f}"


def test_checkpoint_round_trip_with_the_safe_loader(tmp_path):
    adapter = make_adapter(AdapterConfig("latent", "gru", latent_dim=7, **SMALL))
    adapter.module.set_target_stats(torch.randn(20, J, 7), torch.randn(20, 1))
    save_checkpoint(tmp_path / "a.pt", {**adapter_state(adapter), "step": 3})
    loaded, state = load_adapter(tmp_path / "a.pt")  # weights_only=True inside
    history, mask = _history()
    for a, b in zip(
        adapter.module.eval()(history, mask), loaded.module(history, mask), strict=True
    ):
        assert torch.equal(a, b)
    assert state["step"] == 3


def test_bad_checkpoints_and_inputs_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.pt"):
        load_adapter(tmp_path / "nothing.pt")
    save_checkpoint(tmp_path / "policy.pt", {"actor": {}, "config": {}})
    with pytest.raises(ValueError, match="not an adapter checkpoint"):
        load_adapter(tmp_path / "policy.pt")
    net = make_adapter(AdapterConfig(**SMALL)).module
    with pytest.raises(ValueError, match=r"history \[\.\.\., 12, 6, 8\]"):
        net(torch.zeros(2, J, T + 1, 8), torch.ones(2, T + 1, dtype=torch.bool))
    with pytest.raises(ValueError, match="encoder 'rnn'"):
        AdapterConfig(encoder="rnn")
    with pytest.raises(ValueError, match="representation 'implicit'"):
        AdapterConfig(representation="implicit")
    with pytest.raises(ValueError, match="divisible"):
        AdapterConfig(embed_dim=10, heads=4)


def test_explicit_columns_set_the_output_width_survive_a_checkpoint_and_are_checked(tmp_path):
    gains = ("nominal", "torque_limit", "kp", "kd", "range_min", "range_max")
    adapter = make_adapter(AdapterConfig("explicit", columns=gains, **SMALL))
    history, mask = _history()
    assert adapter(history=history, history_mask=mask)[0].shape == (8, J, 6)
    save_checkpoint(tmp_path / "a.pt", adapter_state(adapter))
    assert load_adapter(tmp_path / "a.pt")[0].module.cfg.columns == gains
    old = adapter_state(make_adapter(AdapterConfig(**SMALL)))  # a checkpoint from before
    del old["adapter_config"]["columns"]
    save_checkpoint(tmp_path / "old.pt", old)
    cfg = load_adapter(tmp_path / "old.pt")[0].module.cfg
    assert cfg.columns == ("nominal", "torque_limit", "range_min", "range_max")
    with pytest.raises(ValueError, match=r"adapter.columns=\['kp', 'mass'\].*\['mass'\] unknown"):
        AdapterConfig(columns=["kp", "mass"])
    with pytest.raises(ValueError, match="need distinct names"):
        AdapterConfig(columns=["kp", "kp"])


@pytest.mark.parametrize(
    "name, value",
    [("window", 0), ("heads", 2.5), ("temporal_layers", 0), ("head_hidden", -3),
     ("structure_dim", True)],
)  # fmt: skip
def test_every_adapter_size_must_be_a_positive_integer(name, value):
    with pytest.raises(ValueError, match=rf"adapter {name} must be an integer >= 1, got {value!r}"):
        AdapterConfig(**{name: value})
