"""The adaptive policy: no leak of the true description, collector + ClipPPOLoss, frozen base,
composition equal to the oracle when the estimate is the truth, the checkpoint loader."""

from pathlib import Path

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import ClipPPOLoss

from embodyrl.adaptation import HistoryWindow
from embodyrl.checkpoint import save_checkpoint
from embodyrl.envs.description import (
    ADAPTABLE_COLUMNS,
    ESTIMABLE_COLUMNS,
    JOINT_COLUMNS,
    column_indices,
)
from embodyrl.io import file_sha256
from embodyrl.keys import EST_BODY_DESCRIPTION, EST_JOINT_DESCRIPTION
from embodyrl.modules import URMAConfig, make_urma_actor, make_urma_critic, split_actor
from embodyrl.modules.adapters import AdapterConfig, adapter_state, make_adapter
from embodyrl.modules.adaptive_policy import (
    canonical_joint_description,
    load_adaptive_policy,
    make_adaptive_policy,
)
from embodyrl.tasks.factory import make_env

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "artifacts/base_policy/policy.pt"
URMA = URMAConfig(latent_dim=8, mask_dim=8, core_sizes=(32, 32), decoder_hidden=16,
                  critic_sizes=(32, 32))  # fmt: skip
SMALL = {"window": 4, "embed_dim": 16, "joint_layers": 1, "heads": 2, "head_hidden": 16}
COLS = list(ADAPTABLE_COLUMNS.values())


def _env(num_envs=3, randomized=True):
    rand = {"terms": {"push": False}} if randomized else None
    env = make_env(num_envs, 1, {"episode_length": 6}, rand, nthread=1)
    env.append_transform(HistoryWindow(SMALL["window"]))
    return env


def _adaptive(representation):
    torch.manual_seed(0)
    policy = make_urma_actor(URMA)
    adapter = make_adapter(AdapterConfig(representation, latent_dim=URMA.latent_dim, **SMALL))
    return policy, adapter, make_adaptive_policy(policy, adapter)


def _garbage(td):
    out = td.clone()
    for key in list(out["embodiment"].keys(include_nested=True, leaves_only=True)):
        value = out["embodiment", key]
        out["embodiment", key] = (
            torch.full_like(value, 1e6) if value.is_floating_point() else value + 7
        )
    return out


@pytest.mark.parametrize("representation", ["explicit", "latent"])
def test_garbage_embodiment_leaves_actions_bit_identical(representation):
    _, _, actor = _adaptive(representation)
    td = _env().rollout(5, break_when_any_done=False)[:, -1]  # a window with history
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        clean, dirty = actor(td.clone()), actor(_garbage(td))
    assert not torch.equal(
        td["embodiment", "joint_description"], _garbage(td)["embodiment", "joint_description"]
    )
    for key in ("loc", "scale", "action", EST_BODY_DESCRIPTION):
        assert torch.equal(clean[key], dirty[key]), key


@pytest.mark.parametrize("representation", ["explicit", "latent"])
def test_runs_in_a_collector_and_through_clip_ppo_with_the_base_frozen(representation):
    policy, adapter, actor = _adaptive(representation)
    collector = Collector(_env(), actor, frames_per_batch=3 * 4, total_frames=3 * 4)
    batch = next(iter(collector))
    collector.shutdown()
    assert EST_BODY_DESCRIPTION in batch.keys(include_nested=True)
    batch["advantage"] = torch.randn(*batch.shape, 1)
    batch["value_target"] = torch.randn(*batch.shape, 1)
    loss_module = ClipPPOLoss(actor, make_urma_critic(URMA))
    frozen = [p for p in actor.parameters() if not p.requires_grad]
    assert frozen, "the base policy's parameters are frozen"
    before = [p.detach().clone() for p in frozen]
    adapter_before = [p.detach().clone() for p in adapter.parameters()]
    optimizer = torch.optim.SGD([p for p in loss_module.parameters() if p.requires_grad], lr=0.1)
    losses = loss_module(batch)
    (losses["loss_objective"] + losses["loss_critic"]).backward()
    optimizer.step()
    assert all(p.grad is None for p in frozen)
    assert all(torch.equal(a, b) for a, b in zip(before, frozen, strict=True))
    assert any(
        not torch.equal(a, p) for a, p in zip(adapter_before, adapter.parameters(), strict=True)
    )
    # the caller's own policy is left trainable
    assert all(p.requires_grad for p in policy.parameters())


@pytest.mark.parametrize("representation", ["explicit", "latent"])
def test_an_estimate_equal_to_the_truth_acts_like_the_oracle(representation):
    """On the nominal Go2, an adapter that outputs the canonical parameters exactly (zeroed
    heads, means set to the truth) makes the adaptive policy act as the oracle policy."""
    policy, adapter, actor = _adaptive(representation)
    net = adapter.module
    for head in (net.joint_head, net.global_head):
        torch.nn.init.zeros_(head[-1].weight)
        torch.nn.init.zeros_(head[-1].bias)
    canonical = canonical_joint_description()
    encoder, _ = split_actor(policy)
    with torch.no_grad():
        truth = canonical[:, COLS] if representation == "explicit" else encoder.module(canonical)
        net.joint_mean.copy_(truth)
        net.body_mean.zero_()
    td = _env(randomized=False).rollout(3)[:, -1]
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        oracle, adaptive = policy(td.clone()), actor(td.clone())
    torch.testing.assert_close(adaptive["loc"], oracle["loc"], rtol=0, atol=1e-6)
    torch.testing.assert_close(adaptive["scale"], oracle["scale"], rtol=0, atol=1e-6)
    if representation == "explicit":
        desc = adaptive[EST_JOINT_DESCRIPTION]
        torch.testing.assert_close(desc, canonical.expand_as(desc))


def test_loader_checks_the_latent_adapters_base_policy(tmp_path):
    adapter = make_adapter(AdapterConfig("latent", latent_dim=32, **SMALL))
    good = {**adapter_state(adapter), "base_policy": {"sha256": file_sha256(POLICY)}}
    save_checkpoint(tmp_path / "good.pt", good)
    actor, states = load_adaptive_policy(POLICY, tmp_path / "good.pt")
    assert set(states) == {"policy", "adapter"} and "actor" in states["policy"]
    assert states["adapter"]["base_policy"]["sha256"] == file_sha256(POLICY)
    with pytest.raises(ValueError, match=r"body='mars'; allowed"):  # body reaches the builder
        load_adaptive_policy(POLICY, tmp_path / "good.pt", body="mars")
    adapter_params = {id(p) for p in actor.module[0].module[0].parameters()}
    base = [p for p in actor.parameters() if id(p) not in adapter_params]
    assert base and not any(p.requires_grad for p in base)
    assert all(p.requires_grad for p in actor.module[0].module[0].parameters())
    save_checkpoint(tmp_path / "other.pt", {**good, "base_policy": {"sha256": "0" * 64}})
    with pytest.raises(ValueError, match="trained on the latents of base policy sha256 0000"):
        load_adaptive_policy(POLICY, tmp_path / "other.pt")
    wrong = make_adapter(AdapterConfig("latent", latent_dim=5, **SMALL))
    save_checkpoint(tmp_path / "wrong.pt", adapter_state(wrong))
    with pytest.raises(
        ValueError, match="5-dim latents but the policy's decoder takes latent_dim=32"
    ):
        load_adaptive_policy(POLICY, tmp_path / "wrong.pt")


def test_a_nominal_body_ignores_the_mass_estimate_and_a_bad_source_is_refused():
    torch.manual_seed(0)
    policy = make_urma_actor(URMA)
    adapter = make_adapter(AdapterConfig("explicit", latent_dim=URMA.latent_dim, **SMALL))
    env = _env(randomized=False)
    td = env.reset()
    td = env.rand_step(td)["next"]
    acts = {}
    for body in ("estimate", "nominal"):
        actor = make_adaptive_policy(policy, adapter, body=body)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            before = actor(td.clone())
            with torch.no_grad():  # move only the trunk-mass head's output
                adapter.module.global_head[-1].bias.add_(3.0)
            after = actor(td.clone())
            adapter.module.global_head[-1].bias.sub_(3.0)
        acts[body] = (before, after)
    est_before, est_after = acts["estimate"]
    assert not torch.equal(est_before["loc"], est_after["loc"])  # the estimate is used
    nom_before, nom_after = acts["nominal"]
    assert torch.equal(nom_before["loc"], nom_after["loc"])  # the estimate is not used
    assert not torch.equal(nom_before[EST_BODY_DESCRIPTION], nom_after[EST_BODY_DESCRIPTION])
    with pytest.raises(ValueError, match="body='truth'; allowed"):
        make_adaptive_policy(policy, adapter, body="truth")


@pytest.mark.parametrize("columns", [tuple(ADAPTABLE_COLUMNS), tuple(ESTIMABLE_COLUMNS)])
def test_only_an_adapter_that_estimates_the_gains_can_match_an_oracle_on_drawn_gains(columns):
    """One randomised body (its Kp/Kd drawn): an explicit adapter whose output is the truth in
    its own columns acts as the Oracle only when its columns include the PD gains."""
    torch.manual_seed(0)
    policy = make_urma_actor(URMA)
    cfg = AdapterConfig("explicit", latent_dim=URMA.latent_dim, columns=columns, **SMALL)
    adapter = make_adapter(cfg)
    net = adapter.module
    for head in (net.joint_head, net.global_head):
        torch.nn.init.zeros_(head[-1].weight)
        torch.nn.init.zeros_(head[-1].bias)
    td = _env(num_envs=1).rollout(3)[:, -1]
    truth = td["embodiment", "joint_description"][0]
    canonical = canonical_joint_description()
    kp = JOINT_COLUMNS.index("kp")
    assert not torch.allclose(truth[:, kp], canonical[:, kp])  # the gains were drawn
    with torch.no_grad():
        net.joint_mean.copy_(truth[:, column_indices(columns)])
        net.body_mean.copy_(td["embodiment", "body_description"][0])
    actor = make_adaptive_policy(policy, adapter)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        oracle, adaptive = policy(td.clone()), actor(td.clone())
    same = torch.allclose(adaptive["loc"], oracle["loc"], rtol=0, atol=1e-6)
    assert same == ("kp" in columns)
    assert adaptive[EST_JOINT_DESCRIPTION].shape[-2:] == truth.shape
