"""URMA actor and critic: shapes, joint-count independence, latent entry, precision, PPO."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import ClipPPOLoss

from embodyrl.modules import (
    JOINT_LATENT_KEY,
    URMAActorCore,
    URMAConfig,
    count_parameters,
    make_latent_actor,
    make_urma_actor,
    make_urma_critic,
    split_actor,
)

DESC = ("embodiment", "joint_description")
BODY = ("embodiment", "body_description")

# Small networks keep the tests fast; the layout is the same as the default config.
SMALL = URMAConfig(
    latent_dim=32,
    mask_dim=16,
    core_sizes=(64, 32, 32),
    decoder_hidden=32,
    critic_sizes=(64, 32, 32),
)


def make_td(batch=(6,), num_joints=12, cfg=SMALL, seed=0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)

    def rand(*shape):
        return torch.randn(*batch, *shape, generator=g)

    return TensorDict(
        {
            DESC: rand(num_joints, cfg.joint_desc_dim),
            BODY: rand(cfg.body_desc_dim),
            "joint_state": rand(num_joints, cfg.joint_state_dim),
            "body_state": rand(cfg.body_state_dim),
            "privileged": rand(cfg.privileged_dim),
        },
        batch_size=batch,
    )


@pytest.fixture(scope="module")
def actor():
    torch.manual_seed(0)
    return make_urma_actor(SMALL)


@pytest.fixture(scope="module")
def critic():
    torch.manual_seed(1)
    return make_urma_critic(SMALL)


def core_of(actor) -> URMAActorCore:
    return split_actor(actor)[1].module


def test_shapes_j12(actor, critic):
    td = make_td(batch=(6,), num_joints=12)
    out = actor(td.clone())
    for key in ("loc", "scale", "action"):
        assert out[key].shape == (6, 12)
        assert out[key].dtype == torch.float32
    assert out["action_log_prob"].shape == (6,)
    assert JOINT_LATENT_KEY not in out.keys(True)  # intermediate dropped by default
    assert critic(td.clone())["state_value"].shape == (6, 1)


def test_default_config_sizes():
    cfg = URMAConfig()
    actor, critic = make_urma_actor(cfg), make_urma_critic(cfg)
    out = actor(make_td(batch=(2,), cfg=cfg))
    assert out["loc"].shape == (2, 12)
    assert critic(make_td(batch=(2,), cfg=cfg))["state_value"].shape == (2, 1)
    enc = split_actor(actor)[0].module
    assert enc(torch.zeros(3, 12, 13)).shape == (3, 12, 128)
    assert core_of(actor).joint_encoder.temperature.item() == pytest.approx(1.0)
    assert count_parameters(actor) > 0 and count_parameters(critic) > 0


def test_default_sizes_are_the_envs_and_for_env_reads_them_from_its_spec():
    from embodyrl.envs import Go2Env

    env = Go2Env(num_envs=2, seed=0)
    assert URMAConfig.for_env(env.observation_spec) == URMAConfig()
    cfg = URMAConfig.for_env(env.observation_spec, latent_dim=16)
    assert cfg.latent_dim == 16
    actor, critic = make_urma_actor(cfg), make_urma_critic(cfg)
    td = env.reset()
    assert actor(td.clone())["action"].shape == (2, 12)
    assert critic(td)["state_value"].shape == (2, 1)


@pytest.mark.parametrize("num_joints", [8, 16, 1])
def test_any_number_of_joints(actor, critic, num_joints):
    td = make_td(batch=(4,), num_joints=num_joints)
    out = actor(td.clone())
    assert out["loc"].shape == (4, num_joints)
    assert out["action"].shape == (4, num_joints)
    assert torch.isfinite(out["action_log_prob"]).all()
    assert critic(td.clone())["state_value"].shape == (4, 1)


def test_joint_permutation_equivariance(actor, critic):
    td = make_td(batch=(5,), num_joints=12)
    perm = torch.randperm(12, generator=torch.Generator().manual_seed(3))
    permuted = td.clone()
    permuted[DESC] = td[DESC][:, perm]
    permuted["joint_state"] = td["joint_state"][:, perm]
    loc, loc_p = actor(td.clone())["loc"], actor(permuted)["loc"]
    torch.testing.assert_close(loc_p, loc[:, perm], atol=1e-5, rtol=1e-4)
    v, v_p = critic(td.clone())["state_value"], critic(permuted)["state_value"]
    torch.testing.assert_close(v_p, v, atol=1e-5, rtol=1e-4)


def test_std_depends_on_description_not_state(actor):
    td = make_td(batch=(4,), seed=0)
    other_desc = td.clone()
    other_desc[DESC] = make_td(batch=(4,), seed=1)[DESC]
    other_state = td.clone()
    other_state["joint_state"] = make_td(batch=(4,), seed=2)["joint_state"]
    other_state["body_state"] = make_td(batch=(4,), seed=2)["body_state"]
    other_state[BODY] = make_td(batch=(4,), seed=2)[BODY]
    scale = actor(td.clone())["scale"]
    assert not torch.allclose(actor(other_desc)["scale"], scale)
    out_state = actor(other_state)
    torch.testing.assert_close(out_state["scale"], scale)
    assert not torch.allclose(out_state["loc"], actor(td.clone())["loc"])
    # Initial std is close to exp(init_log_std) = 1 for any description.
    assert (scale - 1.0).abs().max() < 0.2


def test_log_std_bounds():
    cfg = SMALL
    actor = make_urma_actor(cfg)
    head = core_of(actor).log_std_head
    td = make_td(batch=(3,))
    with torch.no_grad():
        head.bias.fill_(100.0)
        hi = actor(td.clone())["scale"]
        head.bias.fill_(-100.0)
        lo = actor(td.clone())["scale"]
    torch.testing.assert_close(hi, torch.full_like(hi, 2.0))
    torch.testing.assert_close(lo, torch.full_like(lo, 1e-8))
    assert cfg.log_std_min == pytest.approx(math.log(1e-8))
    assert cfg.log_std_max == pytest.approx(math.log(2.0))


def test_extra_leading_dims(actor, critic):
    td = make_td(batch=(3, 4), num_joints=12)
    out = actor(td.clone())
    assert out["loc"].shape == (3, 4, 12)
    assert out["action_log_prob"].shape == (3, 4)
    assert critic(td.clone())["state_value"].shape == (3, 4, 1)
    flat = actor(td.reshape(-1).clone())
    torch.testing.assert_close(out["loc"].reshape(-1, 12), flat["loc"])


def test_latent_entry_matches_actor(actor):
    td = make_td(batch=(5,))
    encoder, core = split_actor(actor)
    reference = actor(td.clone())

    # 1. The latent given directly in the tensordict; the encoder is skipped.
    direct = make_latent_actor(actor)
    assert split_actor(direct)[0] is None
    latent_td = td.clone()
    latent_td[JOINT_LATENT_KEY] = encoder.module(td[DESC])
    del latent_td[DESC]  # the latent actor must not need the description
    torch.testing.assert_close(direct(latent_td)["loc"], reference["loc"])
    torch.testing.assert_close(direct(latent_td)["scale"], reference["scale"])

    # 2. A latent source module composed in front of the shared core.
    source = TensorDictModule(
        lambda d: encoder.module(d), in_keys=[DESC], out_keys=[JOINT_LATENT_KEY]
    )
    composed = make_latent_actor(actor, source)
    out = composed(td.clone())
    torch.testing.assert_close(out["loc"], reference["loc"])
    assert out[JOINT_LATENT_KEY].shape == (5, 12, SMALL.latent_dim)

    # The core's parameters are shared, not copied.
    assert split_actor(composed)[1] is core
    assert {id(p) for p in composed.parameters()} <= {id(p) for p in actor.parameters()}


def test_keep_latent_and_tanh_normal():
    spec = Bounded(-2.0, 2.0, shape=(12,))
    actor = make_urma_actor(SMALL, distribution="tanh_normal", spec=spec, keep_latent=True)
    with set_exploration_type(ExplorationType.RANDOM):
        out = actor(make_td(batch=(64,)))
    assert out[JOINT_LATENT_KEY].shape == (64, 12, SMALL.latent_dim)
    assert out["action"].abs().max() <= 2.0
    assert torch.isfinite(out["action_log_prob"]).all()
    latent_actor = make_latent_actor(actor)
    assert latent_actor.module[-1].distribution_class is actor.module[-1].distribution_class
    with pytest.raises(ValueError, match="distribution 'beta'; use 'normal' or 'tanh_normal'"):
        make_urma_actor(SMALL, distribution="beta")


def test_decoder_value_branch_is_stop_grad():
    torch.manual_seed(0)
    actor = make_urma_actor(SMALL)
    core = core_of(actor)
    value_weight = core.joint_encoder.value_head[0].weight
    td = make_td(batch=(8,))

    # Normal case: the value encoder gets gradient (through the joint feature).
    actor(td.clone())["loc"].sum().backward()
    assert value_weight.grad is not None and value_weight.grad.abs().sum() > 0

    # Cut the joint-feature path (zero the core's weights on the feature inputs): the only
    # remaining route from the value encoder to loc is the decoder's value input.
    with torch.no_grad():
        core.core[0].weight[:, : SMALL.joint_feature_dim].zero_()
    actor.zero_grad(set_to_none=True)
    out = actor(td.clone())
    out["loc"].sum().backward()
    assert value_weight.grad is None or value_weight.grad.abs().max() == 0
    # ...yet the decoder does use the value: loc still depends on the joint state.
    shifted = td.clone()
    shifted["joint_state"] = shifted["joint_state"] + 1.0
    with torch.no_grad():
        assert not torch.allclose(actor(shifted)["loc"], out["loc"].detach())
    # ...and the decoder weights on the value inputs do get gradient.
    value_cols = slice(SMALL.core_sizes[-1], SMALL.core_sizes[-1] + SMALL.value_dim)
    assert core.decoder[0].weight.grad[:, value_cols].abs().sum() > 0


def test_mask_softmax_and_temperature(actor):
    enc = core_of(actor).joint_encoder
    assert enc.temperature.item() == pytest.approx(1.0)
    mask = enc.mask(torch.randn(4, 12, SMALL.latent_dim))
    assert mask.shape == (4, 12, SMALL.mask_dim)
    torch.testing.assert_close(mask.sum(-1), torch.ones(4, 12))


def test_orthogonal_init_gains():
    cfg = URMAConfig()
    actor, critic = make_urma_actor(cfg), make_urma_critic(cfg)
    core = core_of(actor)
    # Orthogonal rows of a [1, n] weight have norm equal to the gain.
    assert core.decoder[-1].weight.norm().item() == pytest.approx(0.01, rel=1e-4)
    assert critic.module.head[-1].weight.norm().item() == pytest.approx(1.0, rel=1e-4)
    w = core.core[0].weight  # [512, 266]: orthonormal columns scaled by sqrt(2)
    torch.testing.assert_close(w.T @ w, 2.0 * torch.eye(w.shape[1]), atol=1e-4, rtol=0)
    assert core.log_std_head.bias.item() == cfg.init_log_std
    for m in list(actor.modules()) + list(critic.modules()):
        if isinstance(m, torch.nn.Linear) and m is not core.log_std_head:
            assert m.bias.abs().max() == 0


def test_bf16_autocast(actor, critic):
    td = make_td(batch=(16,))
    with torch.autocast("cpu", dtype=torch.bfloat16), set_exploration_type(ExplorationType.RANDOM):
        out = actor(td.clone())
        value = critic(td.clone())["state_value"]
    for key in ("loc", "scale", "action", "action_log_prob"):
        assert out[key].dtype == torch.float32, key
        assert torch.isfinite(out[key]).all(), key
    assert value.dtype == torch.float32 and torch.isfinite(value).all()
    ref, ref_value = actor(td.clone()), critic(td.clone())["state_value"]
    # bf16 keeps 8 mantissa bits: measured errors are ~0.6 % of the largest output (loc
    # 2e-4 of 0.031, value 0.014 of 2.24); 3 % of the outputs' own size fails a wrong output.
    for key, got, want in (("loc", out["loc"], ref["loc"]), ("value", value, ref_value)):
        size = want.abs().max()
        assert size > 0, key
        assert (got - want).abs().max() <= 0.03 * size, key
    # Backward through the autocast graph works.
    with torch.autocast("cpu", dtype=torch.bfloat16):
        loss = actor(td.clone())["loc"].square().mean() + critic(td.clone())["state_value"].mean()
    loss.backward()
    grads = [p.grad for p in list(actor.parameters()) + list(critic.parameters())]
    assert all(g is None or torch.isfinite(g).all() for g in grads)
    actor.zero_grad(set_to_none=True)
    critic.zero_grad(set_to_none=True)


def test_ppo_loss_decreases():
    torch.manual_seed(0)
    actor, critic = make_urma_actor(SMALL), make_urma_critic(SMALL)
    loss_module = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.0)
    log_prob_key = actor.module[-1].log_prob_key
    loss_module.set_keys(sample_log_prob=log_prob_key)
    keys = loss_module.tensor_keys

    batch = make_td(batch=(64,), seed=5)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        batch = actor(batch)
    assert keys.sample_log_prob in batch.keys(True)
    g = torch.Generator().manual_seed(6)
    batch[keys.advantage] = torch.randn(64, 1, generator=g)
    batch[keys.value_target] = torch.randn(64, 1, generator=g)

    params = list(loss_module.parameters())
    optim = torch.optim.Adam(params, lr=1e-3)

    def total_loss():
        losses = loss_module(batch.clone())
        return sum(v for k, v in losses.items() if k.startswith("loss_")), losses

    initial, initial_terms = total_loss()
    for _ in range(15):
        loss, _ = total_loss()
        optim.zero_grad()
        loss.backward()
        optim.step()
    final, final_terms = total_loss()
    assert final.item() < initial.item()
    assert final_terms["loss_objective"].item() < initial_terms["loss_objective"].item()
    assert final_terms["loss_critic"].item() < initial_terms["loss_critic"].item()


def test_actor_without_previous_action_ignores_that_column_only():
    """``actor_previous_action=False``: the paper's joint state (position, velocity) for the
    actor; the critic still reads the previous action, and the weights load either way."""
    from dataclasses import replace

    from embodyrl.envs.observation import PREV_ACTION_COLUMN

    torch.manual_seed(0)
    with_prev = make_urma_actor(SMALL)
    without = make_urma_actor(replace(SMALL, actor_previous_action=False))
    without.load_state_dict(with_prev.state_dict())  # same entries: the mask is not persistent
    assert set(without.state_dict()) == set(with_prev.state_dict())
    td = make_td(batch=(5,), seed=3)
    other_prev = td.clone()
    other_prev["joint_state"][..., PREV_ACTION_COLUMN] += 1.0
    other_pos = td.clone()
    other_pos["joint_state"][..., 0] += 0.5
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        loc = without(td.clone())["loc"]
        torch.testing.assert_close(without(other_prev)["loc"], loc, rtol=0, atol=0)
        assert not torch.allclose(without(other_pos)["loc"], loc)
        assert not torch.allclose(with_prev(other_prev)["loc"], with_prev(td.clone())["loc"])
        # Same weights, previous action zeroed by hand: the same actions.
        zeroed = td.clone()
        zeroed["joint_state"][..., PREV_ACTION_COLUMN] = 0.0
        torch.testing.assert_close(with_prev(zeroed)["loc"], loc)
    with pytest.raises(ValueError, match="joint_state_dim=2"):
        replace(SMALL, joint_state_dim=2, actor_previous_action=False)
