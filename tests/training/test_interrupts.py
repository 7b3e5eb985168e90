"""Ctrl-C during the PPO update waits for the whole iteration; elsewhere it stops at once;
either way the run ends normally with a checkpoint of whole iterations only."""

from __future__ import annotations

import os
import signal

import pytest
import torch

from embodyrl.checkpoint import load_checkpoint
from embodyrl.training.interrupts import Interrupts
from embodyrl.training.ppo import PPOTrainer
from tests.training.test_exact_resume import make_cfg


def test_a_signal_inside_a_protected_section_is_held_until_check():
    with Interrupts() as stop:
        with stop.protected():
            os.kill(os.getpid(), signal.SIGINT)
            done = True  # reached: the signal did not cut the section
        assert done and stop.pending
        with pytest.raises(KeyboardInterrupt):
            stop.check()
        stop.check()  # raised once only
        with pytest.raises(KeyboardInterrupt):  # outside a section: at once
            os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_a_second_signal_forces_the_stop():
    with Interrupts() as stop, stop.protected():
        os.kill(os.getpid(), signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
        assert stop.forced


def test_ctrl_c_during_the_update_saves_the_whole_iteration(tmp_path):
    trainer = PPOTrainer(make_cfg(), tmp_path / "run")
    learn, calls = trainer._learn, []

    def learn_interrupted_in_iteration_two(data):
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)  # arrives before the update's first step
        out = learn(data)
        calls.append(1)
        return out

    trainer._learn = learn_interrupted_in_iteration_two
    trainer.train()  # returns normally
    saved = load_checkpoint(tmp_path / "run" / "checkpoints" / "latest.pt")
    assert saved["counters"]["iteration"] == len(calls) == 2
    for name, weight in trainer.actor.state_dict().items():  # the update ran to its end
        torch.testing.assert_close(saved["actor"][name], weight, rtol=0, atol=0)
