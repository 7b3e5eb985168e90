"""Evaluation videos: frames follow the chosen env's state, GIFs get written, and a missing
OpenGL backend is a clear error (the periodic evaluator only warns: tests/eval/test_periodic.py)."""

from __future__ import annotations

import os

import mujoco
import numpy as np
import pytest
import torch
from PIL import Image

from embodyrl.eval import video as video_mod
from embodyrl.eval.conditions import make_condition_env, record_condition_videos
from embodyrl.eval.rollout import PROBE, run_trials
from embodyrl.eval.video import record_episode
from embodyrl.keys import NEXT
from embodyrl.modules import URMAConfig, make_urma_actor
from embodyrl.tasks.factory import make_env

SMALL = URMAConfig(latent_dim=8, mask_dim=4, core_sizes=(16,), decoder_hidden=8, critic_sizes=(16,))


class FakeRenderer:
    """Stands in for mujoco.Renderer: an 'image' whose pixels hold the trunk's x, y, z."""

    def __init__(self, model, height, width):
        self.shape = (height, width)

    def update_scene(self, data, camera):
        self.pos = np.array(data.qpos[:3])

    def render(self):
        img = np.zeros((*self.shape, 3), np.float32)
        img[...] = self.pos
        return img

    def close(self):
        pass


class ByteRenderer(FakeRenderer):
    """A FakeRenderer with real image bytes (as GIF writing needs)."""

    def render(self):
        return (super().render() * 1000.0 % 256).astype(
            np.uint8
        )  # frames differ as the robot moves


@pytest.fixture
def fake_renderer(monkeypatch):
    monkeypatch.setattr(video_mod.mujoco, "Renderer", FakeRenderer)


def policy_for(env):
    torch.manual_seed(0)
    return make_urma_actor(SMALL, spec=env.action_spec)


def test_frames_follow_the_chosen_env(fake_renderer):
    env = make_env(3, seed=0)
    frames = record_episode(
        env, policy_for(env), num_steps=9, env_index=2, every=2, width=4, height=3
    )
    assert frames.shape == (5, 3, 4, 3)  # steps 0, 2, 4, 6, 8
    twin = make_env(3, seed=0)  # the same episode again, every env's trunk position read out
    traj = run_trials(twin, policy_for(twin), 9)
    trunk = [
        torch.cat([traj[i]["start", "base_pos"][None], traj[i]["steps", NEXT, PROBE, "base_pos"]])
        [:-1:2].numpy().astype(np.float32) for i in range(3)
    ]  # fmt: skip
    assert np.array_equal(frames[:, 0, 0], trunk[2])  # env 2's trunk, not env 0's
    assert not np.array_equal(frames[:, 0, 0], trunk[0])
    heights = frames[:, 0, 0, 2]
    assert abs(heights[0] - 0.28) < 0.05  # starts standing
    assert not np.allclose(frames[0], frames[-1])  # the robot moved
    with pytest.raises(IndexError, match="env_index 3"):
        record_episode(env, policy_for(env), num_steps=2, env_index=3)
    with pytest.raises(ValueError, match="every=0"):
        record_episode(env, policy_for(env), num_steps=2, every=0)


def test_condition_videos_are_gifs(monkeypatch, tmp_path):
    monkeypatch.setattr(video_mod.mujoco, "Renderer", ByteRenderer)
    env = make_condition_env("payload_5kg", 1, seed=0)
    paths = record_condition_videos(policy_for(env), ["payload_5kg"], tmp_path, num_steps=12)
    assert paths == [tmp_path / "payload_5kg.gif"]
    with Image.open(paths[0]) as gif:  # a card's size: every 4th step of 20 ms, 240 x 180
        assert gif.n_frames == 3 and gif.info["duration"] == 80 and gif.size == (240, 180)


def test_no_gl_is_a_clear_error(monkeypatch):
    def no_context(*args, **kwargs):
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr(video_mod.mujoco, "Renderer", no_context)
    env = make_env(1, seed=0)
    with pytest.raises(RuntimeError, match="MUJOCO_GL=egl"):
        record_episode(env, policy_for(env), num_steps=2)


def test_real_headless_render():
    """The real renderer (EGL, else OSMesa, as ``import embodyrl`` picks without a display):
    a picture that is not blank, the same for the same trials, and that changes as the robot
    moves. CI installs the libraries (Makefile: gl-deps), so there it never skips."""
    if not (os.environ.get("CI") or os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY")):
        pytest.skip("no EGL or OSMesa library found: `make gl-deps` installs them")

    def frames():
        env = make_env(1, seed=0)
        return record_episode(env, policy_for(env), num_steps=9, every=4, width=64, height=48)

    first, again = frames(), frames()
    assert first.shape == (3, 48, 64, 3) and first.dtype == np.uint8
    assert first[0].std() > 10  # not a blank image
    np.testing.assert_array_equal(first, again)
    assert (first[0] != first[-1]).any(-1).mean() > 0.01  # the robot moved in the picture
