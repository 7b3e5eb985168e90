"""A stopped collection keeps every finished trajectory and a rerun continues it: Ctrl-C
(KeyboardInterrupt) and a hard kill; reruns with other settings are refused."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
import torch

import embodyrl.data.collect as collect
from embodyrl.data import Collection, EmbodimentDataset
from embodyrl.data.dataset import PROGRESS
from embodyrl.keys import BLOWUP, NEXT, TERMINATED
from tests.data.conftest import ROOT, tiny_config

TINY_ENV = {"episode_length": 10}


def _finished(root):
    path = root / PROGRESS
    return json.loads(path.read_text())["finished"] if path.is_file() else []


def _assert_same_rows(a, b):
    for split in ("train", "val"):
        x, y = EmbodimentDataset(a, split).data, EmbodimentDataset(b, split).data
        for key in x.keys():  # noqa: SIM118 (a TensorDict iterates its keys only this way)
            assert torch.equal(x[key].clone(), y[key].clone()), (split, key)


def test_ctrl_c_keeps_finished_chunks_and_a_rerun_completes_identically(
    tmp_path, tiny_dataset, monkeypatch
):
    root = tmp_path / "stopped"
    real, calls = Collection.collect_chunk, []

    def interrupted(self, trajs):
        calls.append(list(trajs))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, trajs)

    monkeypatch.setattr(Collection, "collect_chunk", interrupted)
    monkeypatch.setattr(collect, "Collector", _one_fall_a_chunk())
    with pytest.raises(KeyboardInterrupt):
        Collection(tiny_config(root, env=TINY_ENV)).run()
    assert _finished(root) == [0, 1, 2, 3, 4]
    monkeypatch.setattr(Collection, "collect_chunk", real)
    card = Collection(tiny_config(root, env=TINY_ENV)).run()
    assert _finished(root) == list(range(10)) and card["counts"]["trajectories_finished"] == 10
    _assert_same_rows(root, tiny_dataset)  # same data as the uninterrupted collection
    plain = json.loads((tiny_dataset / "card.json").read_text())["episode_ends"]
    # two chunks of 5, each reporting one more fall: each counted once, the stopped one too
    assert card["episode_ends"] == {"falls": plain["falls"] + 2, "blowups": plain["blowups"]}


def _one_fall_a_chunk():
    """A collector whose first batch reports one more fall (env 0, step 2)."""

    class OneFall(collect.Collector):
        def __iter__(self):
            for i, batch in enumerate(super().__iter__()):
                if i == 0:
                    batch[NEXT, TERMINATED][0, 2] = True
                yield batch

    return OneFall


def test_a_card_from_before_the_count_says_unknown_not_zero():
    ends = {"falls": 1, "blowups": 0}
    assert collect._added_ends({}, ends) == ends  # a new dataset
    assert collect._added_ends({"episode_ends": {"falls": 2, "blowups": 1}}, ends) == {
        "falls": 3, "blowups": 1,
    }  # fmt: skip
    old = {"counts": {"trajectories_finished": 5}}  # finished chunks, never counted
    assert collect._added_ends(old, ends) is None
    assert collect._added_ends({"episode_ends": None}, ends) is None


def test_the_card_counts_the_falls_and_blowups_that_reset_an_env(tmp_path, monkeypatch):
    plain = Collection(tiny_config(tmp_path / "plain", env=TINY_ENV)).run()["episode_ends"]
    flagged = []

    class Flagged(collect.Collector):  # the first batch reports one fall and one blow-up
        def __iter__(self):
            for batch in super().__iter__():
                if not flagged:
                    batch[NEXT, TERMINATED][0, 2] = True
                    batch[NEXT, BLOWUP][1, 3] = True
                    flagged.append(True)
                yield batch

    monkeypatch.setattr(collect, "Collector", Flagged)
    card = Collection(tiny_config(tmp_path / "flagged", env=TINY_ENV)).run()
    assert card["episode_ends"] == {"falls": plain["falls"] + 1, "blowups": plain["blowups"] + 1}


def test_killed_collection_resumes_without_losing_or_duplicating(tmp_path):
    root = tmp_path / "killed"
    script = (
        "from tests.data.conftest import tiny_config\n"
        "from embodyrl.data import Collection\n"
        f"Collection(tiny_config({str(root)!r}, num_envs=2, env={TINY_ENV!r})).run()\n"
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.time() + 120
    while len(_finished(root)) < 2 and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _finished(root)
    assert 2 <= len(before) < 10, before
    kept = EmbodimentDataset(root, "train")
    kept_rows = {k: kept.data["features"][i * 24 : (i + 1) * 24].clone()
                 for i, k in enumerate(kept.card["split"]["train"]) if k in before}  # fmt: skip
    Collection(tiny_config(root, num_envs=2, env=TINY_ENV)).run()
    assert _finished(root) == list(range(10))
    train = EmbodimentDataset(root, "train")
    for i, k in enumerate(train.card["split"]["train"]):
        rows = train.data[i * 24 : (i + 1) * 24]
        assert torch.all(rows["traj"] == k)
        if k in kept_rows:  # finished before the kill: not rewritten
            assert torch.equal(rows["features"].clone(), kept_rows[k])


def test_rerun_with_other_settings_is_refused(tiny_dataset):
    with pytest.raises(ValueError, match=r"different \['steps'\]"):
        Collection(tiny_config(tiny_dataset, steps=30, env=TINY_ENV))
    with pytest.raises(ValueError, match="needs adapter="):
        tiny_config(tiny_dataset, policy="adaptive")


class DeadPipe:
    """A stderr whose reader has gone: every write raises."""

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(32, "Broken pipe")


def test_a_rerun_of_a_finished_collection_changes_nothing(tiny_dataset, tmp_path, capsys,
                                                         monkeypatch):  # fmt: skip
    root = tmp_path / "copy"
    shutil.copytree(tiny_dataset, root)
    before = json.loads((root / "card.json").read_text())
    card = Collection(tiny_config(root, env=TINY_ENV)).run()
    assert card["counts"] == before["counts"] and card["data_sha256"] == before["data_sha256"]
    assert card["collect_seconds"] == before["collect_seconds"]  # no chunk ran: no time added
    assert set(before["commits"]) <= set(card["commits"])
    err = capsys.readouterr().err
    assert "| 10/10 [" in err and "| 0/10 [" not in err  # the bar starts at the finished count
    assert "traj/s]" in err
    monkeypatch.setattr(sys, "stderr", DeadPipe())  # the bar goes quiet, the run goes on
    assert Collection(tiny_config(root, env=TINY_ENV)).run()["counts"] == before["counts"]
