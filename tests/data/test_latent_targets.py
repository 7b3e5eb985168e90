"""The latent target: by default the frozen E_lat of the adaptable truth (the paper's), computed
from the dataset's stored columns; ``latent_target=full`` keeps the stored latent of the whole
true description; checkpoints from before the option load as what they learnt."""

import pytest
import torch

from embodyrl.checkpoint import save_checkpoint
from embodyrl.data import EmbodimentDataset
from embodyrl.data.dataset import JOINT_PARAMS, LATENT_TARGET, STORED_COLUMNS
from embodyrl.data.targets import AdaptableLatent
from embodyrl.envs.description import ADAPTABLE_COLUMNS, JOINT_COLUMNS
from embodyrl.modules.adapters import AdapterConfig, adapter_state, load_adapter, make_adapter
from embodyrl.modules.adaptive_policy import canonical_joint_description
from embodyrl.modules.loading import load_policy
from embodyrl.modules.urma import split_actor
from embodyrl.training.adapter_sl import train_adapter
from tests.data.conftest import POLICY
from tests.data.test_adapter_sl_training import cfg


@pytest.fixture(scope="module")
def encoder():
    return split_actor(load_policy(POLICY)[0])[0].module.net.eval()


def test_the_adaptable_latent_drops_the_gain_draws_and_keeps_the_rest(tiny_dataset, encoder):
    data = EmbodimentDataset(tiny_dataset, "train")
    batch = data.windows(torch.arange(0, len(data), 7), 1)
    params = batch[JOINT_PARAMS]
    with torch.no_grad():
        stored = batch[LATENT_TARGET]
        relabelled = AdaptableLatent(encoder, ADAPTABLE_COLUMNS)(params, data.stored_columns)
        # by hand: the canonical description with the four adaptable columns made true
        desc = canonical_joint_description().expand(*params.shape[:-1], -1).clone()
        for name in ADAPTABLE_COLUMNS:
            desc[..., JOINT_COLUMNS.index(name)] = params[..., STORED_COLUMNS.index(name)]
        torch.testing.assert_close(relabelled, encoder(desc))
        # the stored latent also knows the drawn gains: the two differ
        assert (relabelled - stored).abs().max() > 1e-3
        # with every randomised column kept, the relabelled latent is the stored one
        everything = AdaptableLatent(encoder, STORED_COLUMNS)(params, data.stored_columns)
        torch.testing.assert_close(everything, stored, atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match=r"needs columns \['kp'\]"):
        AdaptableLatent(encoder, ["nominal", "kp"])(params[..., :1], ["nominal"])


@pytest.mark.parametrize("target", ["adaptable", "full"])
def test_training_uses_the_chosen_latent_target(tiny_dataset, tmp_path, encoder, target):
    run = cfg(tiny_dataset, "adapter.representation=latent", f"adapter.latent_target={target}")
    train_adapter(run, tmp_path)
    adapter, _ = load_adapter(tmp_path / "best.pt")
    assert adapter.module.cfg.latent_target == target
    data = EmbodimentDataset(tiny_dataset, "train")
    batch = data.windows(torch.arange(len(data)), 1)
    with torch.no_grad():
        labeller = AdaptableLatent(encoder, ADAPTABLE_COLUMNS)
        relabelled = labeller(batch[JOINT_PARAMS], STORED_COLUMNS)
    expected = relabelled if target == "adaptable" else batch[LATENT_TARGET]
    other = batch[LATENT_TARGET] if target == "adaptable" else relabelled
    # the normalisers come from (a sample of) the chosen targets
    mean = adapter.module.joint_mean
    assert (mean - expected.mean(0)).abs().mean() < (mean - other.mean(0)).abs().mean()


def test_a_latent_checkpoint_from_before_the_option_loads_as_full(tmp_path):
    state = adapter_state(make_adapter(AdapterConfig("latent", latent_dim=8)))
    del state["adapter_config"]["latent_target"]
    save_checkpoint(tmp_path / "old.pt", state)
    assert load_adapter(tmp_path / "old.pt")[0].module.cfg.latent_target == "full"
    with pytest.raises(ValueError, match="latent_target 'mean' is not one of"):
        AdapterConfig("latent", latent_target="mean")
