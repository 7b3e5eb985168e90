"""Pipelines: stages expand and validate, chain their outputs, and a kill in stage k resumes
stage k (finished stages are not run again); the adapter pipeline runs RMA's second round."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import re
import signal

import pytest
import torch

from embodyrl.checkpoint import exit_on_bad_input, load_checkpoint
from embodyrl.reports.pipeline_lineage import (
    export_pipeline_adapter,
    export_pipeline_policy,
    pipeline_stages,
)
from embodyrl.signals import Interrupted
from embodyrl.training import adapter_sl
from embodyrl.training.pipeline import (
    PIPELINE_STATE,
    default_runners,
    expand_stages,
    pipeline_spec,
    quickstart_wanted,
    run_pipeline,
)
from embodyrl.training.ppo import PPOTrainer


@pytest.fixture(autouse=True)
def _restore_torch_threads():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def test_the_shipped_pipelines_expand_and_chain_their_stages():
    base = expand_stages(pipeline_spec("base_policy"))
    assert [s.name for s in base][0] == "nominal" and base[-1].name == "base_trim"
    assert len(base) == 8 and base[0].uses == {}
    assert all(s.uses == {"init_from": p.name} for p, s in zip(base, base[1:], strict=False))
    latent = [(s.name, s.uses) for s in expand_stages(pipeline_spec("adapter_latent"))]
    assert latent == [
        ("collect_r1", {}),
        ("train_r1", {"dataset": "collect_r1"}),
        ("collect_r2", {"adapter": "train_r1"}),
        ("train_r2", {"dataset": ["collect_r1", "collect_r2"], "init_from": "train_r1"}),
    ]
    explicit = expand_stages(pipeline_spec("adapter_explicit"))  # round_data=reuse
    assert [s.name for s in explicit] == ["collect_r1", "train_r1", "train_r2"]
    assert explicit[-1].uses == {"dataset": ["collect_r1"], "init_from": "train_r1"}


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"stages": []}, "pipeline.stages"),
        ({"stages": [{"overrides": []}]}, r"pipeline.stages\[0\]"),
        ({"stages": [{"name": "a", "recipe": "collect"}]}, r"stages\[0\].recipe"),
        ({"rounds": 0}, "pipeline.rounds=0"),
        ({"rounds": 2, "round_data": "more"}, "pipeline.round_data='more'"),
        ({"collect": "trajectories=4"}, "pipeline.collect"),
    ],
)
def test_bad_pipeline_configs_are_refused_naming_the_key(spec, match):
    with pytest.raises(ValueError, match=match):
        expand_stages(spec)


def test_an_unknown_pipeline_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="base_policy"):
        pipeline_spec("base_polcy")


def test_no_arguments_and_no_dataset_mean_the_quick_start(tmp_path):
    assert quickstart_wanted({"dataset": str(tmp_path / "none")}, [])
    assert not quickstart_wanted({"dataset": str(tmp_path)}, [])  # a dataset is there
    assert not quickstart_wanted({"dataset": str(tmp_path / "none")}, ["threads=2"])


def test_a_kill_in_stage_two_resumes_stage_two(tmp_path, monkeypatch):
    spec = {**pipeline_spec("smoke"), "run_dir": str(tmp_path / "p")}
    real, killed = default_runners()["ppo_urma"], []
    original = PPOTrainer._learn

    def kill_once(cfg, stage_dir):
        if stage_dir.name != "2_second" or killed:
            return real(cfg, stage_dir)
        killed.append(True)
        calls = []

        def learn(self, data):
            calls.append(1)
            if len(calls) == 2:
                raise KeyboardInterrupt  # mid stage 2, after its first checkpoint
            return original(self, data)

        monkeypatch.setattr(PPOTrainer, "_learn", learn)
        try:
            return real(cfg, stage_dir)
        finally:
            monkeypatch.setattr(PPOTrainer, "_learn", original)

    runners = {"ppo_urma": kill_once}
    with contextlib.suppress(KeyboardInterrupt):  # the trainer may save and re-raise
        assert run_pipeline(spec, runners, progress=lambda _: None) is None
    run = tmp_path / "p"
    assert json.loads((run / PIPELINE_STATE).read_text())["done"] == ["first"]
    first = run / "1_first" / "checkpoints" / "latest.pt"
    stamp = first.stat().st_mtime_ns
    assert (
        load_checkpoint(run / "2_second" / "checkpoints" / "latest.pt")["counters"]["frames"] < 192
    )

    lines: list[str] = []
    out = run_pipeline(spec, runners, progress=lines.append)
    assert out == run / "3_third" / "checkpoints" / "latest.pt"
    assert first.stat().st_mtime_ns == stamp  # stage 1 was not run again
    second = load_checkpoint(run / "2_second" / "checkpoints" / "latest.pt")
    assert second["counters"]["frames"] == 192 and second["counters"]["resumes"] == 1
    assert second["init_from"] == str(first)
    third = load_checkpoint(out)
    assert third["init_from"] == str(run / "2_second" / "checkpoints" / "latest.pt")
    assert third["counters"]["frames"] == 256
    assert any("stage 1/3 first" in line and line.endswith("done") for line in lines)
    assert any("stage 3/3 third" in line for line in lines)
    state = json.loads((run / PIPELINE_STATE).read_text())
    assert state["done"] == ["first", "second", "third"]
    assert "init_from=" in state["commands"]["third"]


def test_a_stage_stopped_by_a_signal_is_not_done_and_the_command_exits_128_plus_it(tmp_path):
    spec = {**pipeline_spec("smoke"), "run_dir": str(tmp_path / "p")}
    ran = []

    def stopped_in_second(cfg, stage_dir):
        ran.append(stage_dir.name)
        if stage_dir.name == "2_second":
            raise Interrupted(signal.SIGTERM, "the stage")
        return True

    stopped = "[pipeline smoke] stage 2/3 second was stopped by SIGTERM (its last save is kept)"
    with pytest.raises(Interrupted, match=re.escape(stopped)):
        run_pipeline(spec, {"ppo_urma": stopped_in_second}, progress=lambda _: None)
    assert json.loads((tmp_path / "p" / PIPELINE_STATE).read_text())["done"] == ["first"]
    recipe = exit_on_bad_input(lambda: run_pipeline(spec, {"ppo_urma": stopped_in_second}))
    with pytest.raises(SystemExit) as stop:  # as the recipes run it
        recipe()
    assert stop.value.code == 143
    assert ran == ["1_first", "2_second", "2_second"]  # the rerun went on where it stopped


def test_a_ppo_stage_that_spends_its_time_budget_is_done(tmp_path):
    """Its budget is an end, as an adapter stage's is (a rerun would find nothing to train)."""
    spec = {"name": "timed", "run_dir": str(tmp_path / "t"), "stages": [
        {"name": "only", "overrides": ["preset=smoke", "logging.wandb_mode=disabled", "threads=1",
                                       "total_frames=100000", "max_minutes=1e-6"]}]}  # fmt: skip
    out = run_pipeline(spec, progress=lambda _: None)
    assert out == tmp_path / "t" / "1_only" / "checkpoints" / "latest.pt"
    assert load_checkpoint(out)["counters"]["frames"] < 100000  # stopped by the budget
    assert json.loads((tmp_path / "t" / PIPELINE_STATE).read_text())["done"] == ["only"]


def test_a_signal_in_an_adapter_stage_leaves_it_to_the_rerun(tmp_path, monkeypatch):
    """The adapter stage cut by SIGTERM is not done; the rerun trains it to its budget."""
    spec = {**pipeline_spec("adapter_smoke"), "rounds": 1, "run_dir": str(tmp_path / "a")}
    steps, loss = [], adapter_sl.normalised_loss

    def signalled(net, batch, kind):
        steps.append(1)
        if len(steps) == 3:
            os.kill(os.getpid(), signal.SIGTERM)  # held until step 3 is saved
        return loss(net, batch, kind)

    monkeypatch.setattr(adapter_sl, "normalised_loss", signalled)
    with pytest.raises(Interrupted) as stop:
        run_pipeline(spec, progress=lambda _: None)
    assert stop.value.exit_code == 143
    run = tmp_path / "a"
    assert json.loads((run / PIPELINE_STATE).read_text())["done"] == ["collect_r1"]
    assert load_checkpoint(run / "2_train_r1" / "latest.pt")["step"] == 3
    monkeypatch.setattr(adapter_sl, "normalised_loss", loss)
    assert run_pipeline(spec, progress=lambda _: None) == run / "2_train_r1" / "best.pt"
    assert load_checkpoint(run / "2_train_r1" / "latest.pt")["step"] == 30  # the smoke budget


def test_a_folder_of_another_pipeline_is_refused(tmp_path):
    run = tmp_path / "p"
    run.mkdir()
    (run / PIPELINE_STATE).write_text(json.dumps({"stages": ["x"], "done": []}))
    spec = {**pipeline_spec("smoke"), "run_dir": str(run)}
    with pytest.raises(ValueError, match="its own pipeline.run_dir"):
        run_pipeline(spec, progress=lambda _: None)


def test_the_adapter_pipeline_runs_the_second_round_on_the_union(tmp_path):
    spec = {**pipeline_spec("adapter_smoke"), "run_dir": str(tmp_path / "a")}
    best = run_pipeline(spec, progress=lambda _: None)
    assert best == tmp_path / "a" / "4_train_r2" / "best.pt"
    state = state_r2 = load_checkpoint(best)
    datasets = state["config"]["dataset"]
    assert datasets == [str(tmp_path / "a" / "1_collect_r1"), str(tmp_path / "a" / "3_collect_r2")]
    assert state["config"]["init_from"] == str(tmp_path / "a" / "2_train_r1" / "best.pt")
    card = json.loads((tmp_path / "a" / "3_collect_r2" / "card.json").read_text())
    assert card["config"]["policy"] == "adaptive"
    assert card["adapter"]["path"] == str(tmp_path / "a" / "2_train_r1" / "best.pt")
    # the export: the last round's adapter, the pipeline's lineage and both rounds' metrics
    text = export_pipeline_adapter(spec, tmp_path / "shipped").read_text()
    lineage = json.loads((tmp_path / "shipped" / "lineage.json").read_text())
    state = json.loads((tmp_path / "a" / PIPELINE_STATE).read_text())
    assert lineage["rebuild"] == "python recipes/adapter_sl.py pipeline=adapter_smoke"
    assert lineage["rebuild"] in text
    assert [s["stage"] for s in lineage["stages"]] == state["stages"]
    assert [s["command"] for s in lineage["stages"]] == [
        state["commands"][n] for n in state["stages"]
    ]
    collect_r1, train_r1, _, train_r2 = lineage["stages"]
    assert collect_r1["counts"]["trajectories_finished"] == 10 and collect_r1["commits"]
    assert train_r2["steps"] == load_checkpoint(tmp_path / "a" / "4_train_r2" / "latest.pt")["step"]
    assert train_r1["stopped"] and train_r2["folder"] == str(tmp_path / "a" / "4_train_r2")
    shipped = load_checkpoint(tmp_path / "shipped" / "adapter.pt")
    assert all(torch.equal(v, state_r2["adapter"][k]) for k, v in shipped["adapter"].items())
    with open(tmp_path / "shipped" / "metrics.csv") as f:
        assert {row["stage_index"] for row in csv.DictReader(f)} == {"0", "1"}


def test_an_unfinished_or_missing_pipeline_is_refused_by_the_lineage(tmp_path):
    with pytest.raises(FileNotFoundError, match="is not a pipeline run folder"):
        pipeline_stages(tmp_path)
    state = {"stages": ["collect_r1", "train_r1"], "done": ["collect_r1"], "commands": {}}
    (tmp_path / PIPELINE_STATE).write_text(json.dumps(state))
    with pytest.raises(ValueError, match=r"unfinished stages \['train_r1'\]: run it to its end"):
        pipeline_stages(tmp_path)


def test_a_ppo_pipeline_exports_with_its_stages_after_its_parents_lineage(tmp_path):
    spec = {**pipeline_spec("smoke"), "run_dir": str(tmp_path / "p")}
    last = run_pipeline(spec, progress=lambda _: None)
    state = export_pipeline_policy(spec, tmp_path / "parent")
    lineage = json.loads((tmp_path / "parent" / "lineage.json").read_text())
    commands = json.loads((tmp_path / "p" / PIPELINE_STATE).read_text())["commands"]
    assert lineage["rebuild"] == "python recipes/ppo_urma.py pipeline=smoke"
    assert [s["stage"] for s in lineage["stages"]] == ["first", "second", "third"]
    assert [s["command"] for s in lineage["stages"]] == [commands[n] for n in commands]
    assert [s["frames"] for s in lineage["stages"]] == [192, 192, 256]
    assert lineage["stages"][1]["init_from"] == str(
        tmp_path / "p" / "1_first/checkpoints/latest.pt"
    )
    shipped = load_checkpoint(tmp_path / "parent" / "policy.pt")
    assert "optimizer" not in shipped and state["counters"] == shipped["counters"]
    assert all(
        torch.equal(v, load_checkpoint(last)["actor"][k]) for k, v in shipped["actor"].items()
    )
    with open(tmp_path / "parent" / "metrics.csv") as f:
        frames = [(r["stage_index"], float(r["lineage_frames"])) for r in csv.DictReader(f)]
    assert {s for s, _ in frames} == {"0", "1", "2"} and frames[-1][1] == 192 + 192 + 256

    # a pipeline started from that shipped policy: its lineage comes first, then the stage
    child = {"name": "child", "run_dir": str(tmp_path / "c"), "stages": [{"name": "only",
             "overrides": ["preset=smoke", "logging.wandb_mode=disabled", "threads=1",
                           f"init_from={tmp_path / 'parent' / 'policy.pt'}"]}]}  # fmt: skip
    run_pipeline(child, progress=lambda _: None)
    export_pipeline_policy(child, tmp_path / "child")
    stages = json.loads((tmp_path / "child" / "lineage.json").read_text())["stages"]
    assert [s.get("stage") for s in stages] == ["first", "second", "third", "only"]
    with open(tmp_path / "child" / "metrics.csv") as f:  # the parent's CSV is merged: not again
        assert {r["stage_index"] for r in csv.DictReader(f)} == {"0"}


def test_an_adapter_pipeline_is_not_exported_as_a_policy(tmp_path):
    state = {"stages": ["c"], "done": ["c"], "commands": {"c": "python recipes/collect.py"}}
    (tmp_path / "c" / "1_c").mkdir(parents=True)
    (tmp_path / "c" / "1_c" / "card.json").write_text(json.dumps({"counts": {}}))
    (tmp_path / "c" / PIPELINE_STATE).write_text(json.dumps(state))
    with pytest.raises(ValueError, match="'x' is not a PPO pipeline"):
        export_pipeline_policy({"name": "x", "run_dir": str(tmp_path / "c")}, tmp_path / "out")


def test_the_export_recipes_refuse_an_unfinished_pipeline_in_one_line(tmp_path, monkeypatch):
    from recipes.export_adapter import main as export_adapter_recipe
    from recipes.export_policy import main as export_policy_recipe

    monkeypatch.chdir(tmp_path)
    for name, recipe in (("base_policy", export_policy_recipe),
                         ("adapter_explicit", export_adapter_recipe)):  # fmt: skip
        run = tmp_path / "runs" / "pipelines" / name
        run.mkdir(parents=True)
        (run / PIPELINE_STATE).write_text(json.dumps({"stages": ["a", "b"], "done": ["a"]}))
        with pytest.raises(SystemExit, match=r"^error: pipeline .* has unfinished stages \['b'\]"):
            recipe(["--pipeline", name, str(tmp_path / "out")])
    with pytest.raises(SystemExit, match="^error: .*not a pipeline run folder"):
        export_policy_recipe(["--pipeline", "implicit", str(tmp_path / "out")])


def test_the_training_bar_shows_the_whole_pipeline(tmp_path):
    """Each stage's bar: the pipeline's share done, the stage, and the time left to the
    pipeline's end (the later stages' frames at this stage's rate)."""
    import io

    from embodyrl.pipeline_span import pipeline_desc
    from embodyrl.training.progress import RunProgress

    spec = {**pipeline_spec("smoke"), "run_dir": str(tmp_path / "p")}  # 192, 192, 256 frames
    bars: dict[str, str] = {}
    descs: dict[str, str | None] = {}  # what a collection's or an adapter run's bar says

    def half_a_stage(cfg, stage_dir):
        out = io.StringIO()
        bar = RunProgress(cfg["total_frames"], None, frames=0, wall_s=0.0, file=out)
        bar.update(cfg["total_frames"] // 2, 1.0)  # half the stage in 1 s
        bar.close()
        bars[stage_dir.name] = out.getvalue()
        descs[stage_dir.name] = pipeline_desc()
        return True

    run_pipeline(spec, {"ppo_urma": half_a_stage}, progress=lambda _: None)
    second = bars["2_second"]  # 30 % before it, 30 % its own: half of it is 45 %
    assert "pipeline smoke 2/3 second (192 frames)" in second and " 45%|" in second
    assert "00:01<00:01 left in the stage, 00:04 in the pipeline, 96 frames/s" in second
    assert "00:01 in the pipeline" in bars["3_third"] and " 80%|" in bars["3_third"]
    assert descs["2_second"] == "pipeline smoke 2/3 second (30% before it)"
    assert pipeline_desc() is None
    out = io.StringIO()  # outside a pipeline: the stage's own bar
    RunProgress(100, None, frames=0, wall_s=0.0, file=out).update(50, 1.0)
    assert "pipeline" not in out.getvalue() and " 50%|" in out.getvalue()
