"""preset=implicit end to end at smoke size: PPO trains the implicit policy from the nominal
policy's weights, its checkpoints load as an implicit policy that ignores the description,
and the run resumes."""

from __future__ import annotations

from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from embodyrl import keys
from embodyrl.checkpoint import load_checkpoint
from embodyrl.eval.periodic import PeriodicEvaluator
from embodyrl.modules.implicit import is_implicit
from embodyrl.modules.loading import load_policy
from embodyrl.training.ppo import PPOTrainer
from embodyrl.zoo import load_policy as zoo_policy

REPO = Path(__file__).resolve().parents[2]
WINDOW = 5
TINY = [
    "preset=implicit",
    "num_envs=8",
    "steps_per_env=8",
    "total_frames=192",  # 3 iterations
    "eval.every=3",
    "eval.num_envs=2",
    "eval.steps=10",
    "eval.conditions=[fr_leg_0.1]",
    "checkpoint.every=1",
    "checkpoint.keep_last=5",
    "+env.episode_length=20",
    f"env.history_window={WINDOW}",
    "implicit.hidden_sizes=[16]",
    "ppo.minibatches=2",
    "ppo.epochs=1",
    "threads=1",
    "logging.wandb_mode=disabled",
]


def make_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        return compose("ppo_urma", overrides=[*TINY, *overrides])


def train(cfg, run_dir: Path) -> tuple[PPOTrainer, dict]:
    trainer = PPOTrainer(cfg, run_dir, PeriodicEvaluator(cfg.eval, cfg.env, cfg.seed))
    return trainer, trainer.train()


def test_preset_implicit_trains_from_the_nominal_policy_and_ignores_the_description(tmp_path):
    threads = torch.get_num_threads()
    cfg = make_cfg()
    assert cfg.init_from == "artifacts/nominal_policy/policy.pt"
    assert cfg.randomization.terms.joint_limit_scale.prob == 0.15  # the base policy's bodies
    trainer, metrics = train(cfg, tmp_path)
    torch.set_num_threads(threads)
    assert trainer.counters["frames"] == 192 and "eval/fr_leg_0.1/return" in metrics
    assert all(torch.isfinite(torch.tensor(metrics[k])) for k in metrics if k.startswith("loss/"))
    assert "eval/no_adaptation/return" not in metrics  # it has no description to withhold

    nominal = zoo_policy("nominal_policy")[0].state_dict()
    start = load_checkpoint(tmp_path / "checkpoints" / "ckpt_000000.pt")["actor"]
    end = load_checkpoint(tmp_path / "checkpoints" / "latest.pt")["actor"]
    for name, value in nominal.items():  # every URMA weight copied, then trained
        torch.testing.assert_close(start[name], value, rtol=0, atol=0)
    history = [k for k in end if ".history." in k]
    assert history and not set(history) & set(nominal)
    assert any(not torch.equal(start[k], end[k]) for k in history)

    actor, _ = load_policy(tmp_path / "checkpoints" / "latest.pt")
    assert is_implicit(actor)
    td = trainer.env.reset()
    assert td.get(keys.HISTORY).shape[-2:] == (WINDOW, 8)
    other = td.clone()
    other.set(keys.JOINT_DESCRIPTION, torch.zeros_like(td.get(keys.JOINT_DESCRIPTION)))
    other.set(keys.BODY_DESCRIPTION, torch.full_like(td.get(keys.BODY_DESCRIPTION), 2.0))
    with torch.no_grad():
        a, b = actor(td.clone()).get(keys.LOC), actor(other).get(keys.LOC)
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    trainer.env.close()

    resumed, _ = train(
        make_cfg(
            f"resume={tmp_path / 'checkpoints' / 'latest.pt'}", "total_frames=256", "init_from=null"
        ),
        tmp_path,
    )
    torch.set_num_threads(threads)
    assert resumed.counters["frames"] == 256 and resumed.counters["resumes"] == 1
