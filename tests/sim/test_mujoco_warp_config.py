"""Choosing the simulator from the config: names and devices are checked where the config is
built, with the allowed values; without Warp installed, asking for it says how to get it."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import builtins
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from embodyrl.config_utils import dataclass_from_dict
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.modules import URMAConfig
from embodyrl.robots.go2 import build_model
from embodyrl.sim import MujocoCpuBackend
from embodyrl.sim.factory import BACKENDS, make_backend

CONFIGS = str(Path(__file__).resolve().parents[2] / "configs")


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"backend": "physx"}, r"backend='physx' is unknown; allowed: \['mujoco_cpu', 'warp'\]"),
        ({"backend": "Warp"}, r"backend='Warp' is unknown"),
        ({"warp_device": "gpu"}, r"warp_device='gpu' is not a Warp device; allowed: 'cpu'"),
        ({"warp_device": "cuda:x"}, r"warp_device='cuda:x'"),
        ({"warp_device": 0}, r"warp_device=0"),
    ],
)
def test_bad_backend_settings_are_refused_with_the_allowed_values(overrides, message):
    with pytest.raises(ValueError, match=message):
        dataclass_from_dict(Go2EnvConfig, overrides, "env")


def test_good_backend_settings_pass():
    for backend in BACKENDS:
        for device in ("cpu", "cuda", "cuda:1"):
            Go2EnvConfig(backend=backend, warp_device=device).check()


def test_the_default_is_the_c_engine():
    env = Go2Env(num_envs=2, seed=0, nthread=1)
    assert Go2EnvConfig().backend == "mujoco_cpu" and isinstance(env.sim, MujocoCpuBackend)
    assert env.device == torch.device("cpu") and not env.sync_free  # sync_free="auto"


def test_the_c_engine_cannot_feed_an_env_on_a_gpu_and_sync_free_is_a_bool_or_auto():
    with pytest.raises(ValueError, match=r"device='cuda' needs a simulator on that device"):
        Go2Env(num_envs=2, device="cuda")
    with pytest.raises(TypeError, match=r"sync_free \(true, false or 'auto'\) must be true"):
        Go2EnvConfig(sync_free="yes")
    env = Go2Env(num_envs=2, cfg=Go2EnvConfig(sync_free=True, episode_length=2), nthread=1)
    assert env.sync_free  # on the C engine too (its reset_where picks rows on the host)
    steps = env.rollout(5, break_when_any_done=False)
    assert steps["next", "step_count"].flatten(1).tolist() == [[1, 2, 1, 2, 1]] * 2


def test_unknown_names_are_refused_by_the_factory_too():
    with pytest.raises(ValueError, match="backend='bullet' is unknown"):
        make_backend("bullet", build_model(), 2, 4)


def test_warp_without_its_packages_names_the_extra(monkeypatch):
    real_import = builtins.__import__

    def no_warp(name, *args, **kwargs):
        if name.startswith(("warp", "mujoco_warp", "embodyrl.sim.mujoco_warp")):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "embodyrl.sim.mujoco_warp", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_warp)
    with pytest.raises(ImportError, match=r"pip install -e '\.\[warp\]'"):
        make_backend("warp", build_model(), 2, 4)


def test_gpu_paper_is_base_at_paper_scale_on_warp():
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        base = OmegaConf.to_container(compose("ppo_urma", overrides=["preset=base"]))
        paper = OmegaConf.to_container(compose("ppo_urma", overrides=["preset=gpu_paper"]))
    assert paper["num_envs"] == 4096
    env = dataclass_from_dict(Go2EnvConfig, paper["env"], "env")
    assert (env.backend, env.warp_device) == ("warp", "cuda")
    model = dataclass_from_dict(URMAConfig, paper["model"], "model")
    reference = URMAConfig()  # the paper's sizes
    for key in paper["model"]:
        assert _plain(getattr(model, key)) == _plain(getattr(reference, key)), key
    # Apart from scale, backend, model size and bookkeeping, it is preset=base.
    changed = {k for k in paper if paper[k] != base[k]}
    assert changed == {
        "run_name",
        "num_envs",
        "total_frames",
        "env",
        "model",
        "ppo",
        "eval",
        "checkpoint",
    }
    env_changed = {k for k in paper["env"] if paper["env"][k] != base["env"].get(k)}
    assert env_changed == {"backend", "warp_device"}
    assert {k for k in paper["ppo"] if paper["ppo"][k] != base["ppo"][k]} == {"epochs"}


def _plain(value):
    return tuple(value) if isinstance(value, list | tuple) else value
