"""Exporting a run: init_from keeps its ancestry across resumes and the model card shows it."""

from __future__ import annotations

import json

import pytest
import torch

from embodyrl.checkpoint import load_checkpoint, save_checkpoint
from embodyrl.provenance import lineage, machine_label
from embodyrl.reports.lineage import read_lineage
from embodyrl.reports.model_card import export_run, render_card, write_evaluation
from embodyrl.training.ppo import PPOTrainer
from tests.eval.test_plots import write_eval_csv
from tests.training.test_ppo_trainer import QUICK, make_cfg

NO_EVAL = QUICK  # no evaluator: the trainer evaluates only what it is given


def frozen_chain(folder) -> list[dict]:
    """The lineage frozen in ``folder/lineage.json``, newest first (as ``lineage`` gives it)."""
    return list(reversed(read_lineage(folder / "lineage.json")["stages"]))


def test_init_from_starts_a_new_run_from_the_weights(tmp_path):
    parent = PPOTrainer(make_cfg(*NO_EVAL), tmp_path / "parent")
    parent.train()
    parent_ckpt = tmp_path / "parent" / "checkpoints" / "latest.pt"
    child = PPOTrainer(make_cfg(*NO_EVAL, f"init_from={parent_ckpt}"), tmp_path / "child")
    for p, c in zip(parent.actor.parameters(), child.actor.parameters(), strict=True):
        assert torch.equal(p, c)
    assert child.counters["iteration"] == 0 and child.counters["frames"] == 0
    child.logger.close()


def test_lineage_survives_resume_and_reaches_the_model_card(tmp_path):
    PPOTrainer(make_cfg(*NO_EVAL), tmp_path / "parent").train()
    parent_ckpt = tmp_path / "parent" / "checkpoints" / "latest.pt"
    PPOTrainer(make_cfg(*NO_EVAL, f"init_from={parent_ckpt}"), tmp_path / "child").train()
    child_ckpt = tmp_path / "child" / "checkpoints" / "latest.pt"
    resumed = PPOTrainer(
        make_cfg(*NO_EVAL, f"resume={child_ckpt}", "total_frames=320"), tmp_path / "child"
    )
    resumed.train()
    state = load_checkpoint(child_ckpt)
    assert state["init_from"] == str(parent_ckpt)  # the resume config had no init_from
    assert len(state["commits"]) == 2  # one per training segment
    assert state["machines"] == [machine_label()] * 2  # and the machine each one ran on

    chain = lineage(state)
    assert [run.get("init_from") for run in chain] == [str(parent_ckpt), None]
    assert [run["iteration"] for run in chain] == [5, 3] and chain[0]["resumes"] == 1

    results = {"nominal": {"survival": 1.0, "tracking_xy": 0.8}}
    card = export_run(child_ckpt, tmp_path / "export", results, {"nominal/survival": True})
    text = card.read_text()
    assert "## Lineage" in text and str(parent_ckpt) in text
    assert "trained at commit" in text and "exported at commit" in text
    assert "From scratch: 512 frames" in text and "1 resumes" in text
    assert "an inference checkpoint" in text  # the file it wrote, not the training checkpoint
    assert f"converted from `{child_ckpt}`" in text
    assert "| machine |" in text and f"| {machine_label()} |" in text  # whose wall-clock it is
    assert load_checkpoint(tmp_path / "export" / "policy.pt")["machines"] == state["machines"]
    for name in ("policy.pt", "metrics.csv", "learning_curve.png"):
        assert (tmp_path / "export" / name).is_file()
    assert json.loads((tmp_path / "export" / "eval.json").read_text())["results"] == results

    # The chain is frozen at export: a newer policy taking over the parent's path later (as a
    # new base policy takes over its artifact folder) does not rewrite this card's lineage.
    assert frozen_chain(tmp_path / "export") == chain
    save_checkpoint(parent_ckpt, load_checkpoint(child_ckpt))  # the parent path, taken over
    text = render_card(tmp_path / "export").read_text()
    assert "From scratch: 512 frames" in text
    assert len(lineage(state)) > len(chain)  # computed now, the chain loops through that path


def test_lineage_follows_a_moved_parent_given_its_new_path(tmp_path):
    parent = {
        "config": {"run_name": "parent"},
        "counters": {"iteration": 4, "frames": 40, "wall_clock_s": 2.0, "resumes": 0},
    }
    save_checkpoint(tmp_path / "moved.pt", parent)
    state = {
        "config": {"run_name": "child", "init_from": str(tmp_path / "old_place.pt")},
        "counters": {"iteration": 2, "frames": 10, "wall_clock_s": 1.0, "resumes": 0},
    }
    assert lineage(state)[-1]["missing"]  # the recorded path names nothing now
    chain = lineage(state, parent=str(tmp_path / "moved.pt"))
    assert [run["run_name"] for run in chain] == ["child", "parent"]
    assert chain[0]["init_from"] == str(tmp_path / "moved.pt")
    with pytest.raises(FileNotFoundError, match=r"lineage_parent='.*typo.pt': no such checkpoint"):
        lineage(state, parent=str(tmp_path / "typo.pt"))  # not frozen in as a missing ancestor


def test_export_freezes_the_lineage_through_a_moved_parent(tmp_path):
    """The base policy's case: the new run takes over the folder its parent was started from,
    so the parent moved first and the export is told where (``lineage_parent``)."""
    PPOTrainer(make_cfg(*NO_EVAL), tmp_path / "parent").train()
    parent_ckpt = tmp_path / "parent" / "checkpoints" / "latest.pt"
    PPOTrainer(make_cfg(*NO_EVAL, f"init_from={parent_ckpt}"), tmp_path / "child").train()
    moved = tmp_path / "moved_parent.pt"
    parent_ckpt.rename(moved)
    child_ckpt = tmp_path / "child" / "checkpoints" / "latest.pt"
    results = {"nominal": {"survival": 1.0}}
    export_run(child_ckpt, tmp_path / "export", results, {}, lineage_parent=moved)
    chain = frozen_chain(tmp_path / "export")
    assert chain[0]["init_from"] == str(moved)
    assert [run["iteration"] for run in chain] == [3, 3] and "missing" not in chain[-1]
    export_run(child_ckpt, tmp_path / "unmoved", results, {})  # without it: marked missing
    assert frozen_chain(tmp_path / "unmoved")[-1]["missing"]


def test_an_ancestor_with_a_frozen_chain_ends_the_walk_with_it(tmp_path):
    """Run 4 was started from the folder run 5 now holds: walking run 4's recorded init_from
    would loop through run 5, so run 4's frozen lineage.json is used instead."""
    PPOTrainer(make_cfg(*NO_EVAL), tmp_path / "first").train()
    first = tmp_path / "first" / "checkpoints" / "latest.pt"
    PPOTrainer(make_cfg(*NO_EVAL, f"init_from={first}"), tmp_path / "second").train()
    second = tmp_path / "second" / "checkpoints" / "latest.pt"
    export_run(second, tmp_path / "second_export", {}, {})  # freezes [second, first]
    frozen = frozen_chain(tmp_path / "second_export")
    assert [run["iteration"] for run in frozen] == [3, 3]
    save_checkpoint(first, load_checkpoint(second))  # first's path, taken over by another run
    state = {
        "config": {"run_name": "third", "init_from": str(tmp_path / "second_export" / "policy.pt")},
        "counters": {"iteration": 1, "frames": 8, "wall_clock_s": 1.0, "resumes": 0},
    }
    chain = lineage(state)
    assert chain[1:] == frozen and len(chain) == 3
    (tmp_path / "second_export" / "lineage.json").write_text(json.dumps([{"run_name": "other"}]))
    assert len(lineage(state)) > 3  # a frozen chain of another checkpoint is not used


def test_lineage_marks_a_missing_ancestor(tmp_path):
    state = {
        "config": {"run_name": "child", "init_from": str(tmp_path / "gone.pt")},
        "counters": {"iteration": 2, "frames": 10, "wall_clock_s": 1.0, "resumes": 0},
    }
    chain = lineage(state)
    assert chain[-1] == {"run_name": str(tmp_path / "gone.pt"), "missing": True}


def test_the_card_embeds_the_per_condition_eval_curves(tmp_path):
    state = {
        "counters": {"frames": 1000, "iteration": 2, "wall_clock_s": 60.0, "resumes": 0},
        "config": {"run_name": "toy"},
    }
    torch.save(state, tmp_path / "policy.pt")
    write_evaluation(tmp_path, {"nominal": {"survival": 1.0}}, {"nominal/survival": True})
    write_eval_csv(tmp_path / "metrics.csv")
    text = render_card(tmp_path).read_text()
    assert "![periodic evaluation per condition](eval_curves.png)" in text
    assert (tmp_path / "eval_curves.png").read_bytes()[:4] == b"\x89PNG"

    write_eval_csv(tmp_path / "metrics.csv", conditions=())  # the nominal robot only
    (tmp_path / "eval_curves.png").unlink()
    assert "eval_curves.png" not in render_card(tmp_path).read_text()
    assert not (tmp_path / "eval_curves.png").exists()
