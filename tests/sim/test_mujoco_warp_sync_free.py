"""The sync-free training path on MuJoCo Warp (Warp's CPU device): env steps, partial resets,
embodiment randomisation and one PPO iteration make no host read or copy per step, and the
sync-free env is the same env as the CPU path's.

``HostReads`` counts the calls that on CUDA would copy or synchronise; on the CPU nothing is
copied, so what is shown is that the code makes no such call per step (docs/gpu.md).
"""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
from pathlib import Path

import pytest
import torch

from embodyrl import keys
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.config import CommandConfig
from embodyrl.robots.go2 import build_model
from embodyrl.robots.go2 import constants as go2
from embodyrl.tasks.factory import make_env
from tests.sim.host_reads import HostReads
from tests.sim.test_mujoco_cpu import standing
from tests.sim.warp_trainer import smoke_trainer

pytest.importorskip("mujoco_warp", reason="the warp extra is not installed")
from embodyrl.sim.mujoco_warp import MujocoWarpBackend  # noqa: E402

pytestmark = pytest.mark.warp

WARP = {"backend": "warp", "sync_free": True}
#: Every per-step and per-reset path of the randomisation: curriculum, mid-episode redraws,
#: pushes (every ~0.3 s), locked legs.
RANDOMIZATION = {
    "curriculum": {"initial_level": 0.5, "step": 0.1},
    "mid_episode_prob": 0.2,
    "terms": {"push": {"interval_s": 0.3}, "joint_limit_scale": {"lock_prob": 0.5}},
}


def _steps(env, td, n: int, action: torch.Tensor):
    for _ in range(n):
        td["action"] = action
        _, td = env.step_and_maybe_reset(td)
    return td


def test_reset_where_resets_the_masked_worlds_only():
    warp = MujocoWarpBackend(build_model(), 3, go2.N_SUBSTEPS)
    for _ in range(5):
        warp.step(torch.tensor(go2.HOME_POSE).expand(3, -1) + 0.3)
    before = warp.state_dict()
    qpos, qvel = standing(3)
    warp.reset_where(torch.tensor([False, True, False]), qpos + 1.0, qvel)
    after = warp.state_dict()
    assert torch.equal(after["qpos"][1], qpos[1] + 1.0) and float(after["time"][1]) == 0.0
    assert torch.equal(after["sensordata"][1], torch.zeros_like(after["sensordata"][1]))
    for name in ("qpos", "qvel", "time", "qacc_warmstart", "sensordata"):
        assert torch.equal(after[name][[0, 2]], before[name][[0, 2]]), name


def test_sync_free_steps_and_resets_read_nothing_to_the_host():
    """Steps with partial resets every few steps (episodes of 4), the full randomisation, the
    history window and the masked reset of TorchRL's step_and_maybe_reset: no counted call at
    all, for 3 steps as for 9."""
    env = make_env(4, 0, {**WARP, "episode_length": 4, "history_window": 3}, RANDOMIZATION)
    action = 0.2 * torch.randn(4, 12, generator=torch.Generator().manual_seed(0))
    td = _steps(env, env.reset(), 2, action)
    counts = []
    for n in (3, 9):
        with HostReads() as reads:
            td = _steps(env, td, n, action)
        counts.append(dict(reads.calls))
    assert counts == [{}, {}]
    base, randomization = env.base_env, env.transform[0]
    steps = base.step_counter()
    assert int(steps.max()) < 4  # episodes did end and restart...
    filled = td[keys.HISTORY_MASK].sum(-1)  # ...and so did their history windows
    assert torch.equal(filled, (steps + 1).clamp(max=3)), (filled, steps)
    assert randomization.metrics()["curriculum/episodes"] >= 4  # levels moved at resets
    body = base.description()[1][:, 0] * 5.0  # trunk-mass offsets the env observes...
    torch.testing.assert_close(body, randomization.trunk_mass_offset[:, 0])  # ...are drawn


def test_sync_free_env_is_the_cpu_path_env():
    """Same seed, same actions: the same observations, rewards and dones (the paths draw
    different random streams, so the commands are fixed values, resampled at every step: the
    masked redraw and its heading reset run); a NaN action resets its env as a blow-up
    instead of raising."""
    fixed = {"vx": (0.4, 0.4), "vy": (-0.1, -0.1), "yaw_rate": (0.3, 0.3), "zero_prob": 0.0}
    commands = CommandConfig(**fixed, resample_prob=1.0)
    cfgs = [Go2EnvConfig(backend="warp", commands=commands, sync_free=s) for s in (False, True)]
    envs = [Go2Env(2, seed=4, cfg=cfg) for cfg in cfgs]
    actions = 0.3 * torch.randn(12, 2, 12, generator=torch.Generator().manual_seed(1))
    outs = []
    for env in envs:
        td, steps = env.reset(), []
        for a in actions:
            td["action"] = a
            td = env.step(td)["next"]
            steps.append(td.clone())
        outs.append(torch.stack(steps))
    for key in ("joint_state", "body_state", "privileged", "reward", "done", "command"):
        assert torch.equal(outs[0][key], outs[1][key]), key
    cpu_path, sync_free = envs
    td["action"] = torch.stack([torch.zeros(12), torch.full((12,), float("nan"))])
    with pytest.raises(ValueError, match="NaN or inf in envs \\[1\\]"):
        cpu_path.step(td.clone())
    out = sync_free.step(td)["next"]
    assert out["blowup"].flatten().tolist() == [False, True]
    assert torch.isfinite(out["reward"]).all() and torch.isfinite(out["joint_state"]).all()
    assert sync_free.blowup_count == 1 and sync_free.step_counter().tolist() == [13, 0]


def _trainer(tmp_path: Path, steps_per_env: int):
    return smoke_trainer(
        tmp_path / f"t{steps_per_env}",
        f"steps_per_env={steps_per_env}",
        f"total_frames={8 * steps_per_env}",
        "checkpoint.every=100",
        "++env.sync_free=true",
        "env.episode_length=3",  # episodes end in both batches (the logged returns)
    )


def test_a_sync_free_ppo_iteration_reads_per_batch_not_per_step(tmp_path):
    """One whole iteration (collect with resets, GAE, 2 x 2 clipped-PPO minibatches, logging,
    the final checkpoint) of 4 and of 8 steps per env: the same host reads (per minibatch:
    the loss statistics and the adaptive learning rate's KL; per batch: the logged metrics),
    none per step."""
    threads = torch.get_num_threads()
    counts = []
    try:
        for steps in (4, 8):
            trainer = _trainer(tmp_path, steps)
            with HostReads() as reads:
                trainer.train()
            assert trainer.counters["frames"] == 8 * steps
            counts.append(reads.calls)
    finally:
        torch.set_num_threads(threads)
    assert counts[0] == counts[1], set(counts[0].items()) ^ set(counts[1].items())
    assert counts[0]  # the counter does see the per-batch reads
