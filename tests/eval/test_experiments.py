"""``recipes/evaluate.py experiment=<name>``: every experiment at smoke size on the shipped
models (tables, plots, S_rel, the change split and convergence, foot contacts), resuming from
its partial results, and bad experiment configs refused with the key and the value."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

from embodyrl.checkpoint import load_checkpoint
from embodyrl.eval.paper.config import experiment_config
from embodyrl.eval.paper.outputs import write_outputs
from embodyrl.eval.paper.resume import seed_partial
from embodyrl.eval.paper.run import condition_groups, make_setup, run_experiment, run_group
from embodyrl.eval.paper.suite import planned
from embodyrl.io import file_sha256
from embodyrl.paths import config_dir
from embodyrl.zoo import resolve

ROOT = Path(__file__).resolve().parents[2]


def spec(name: str) -> dict:
    return yaml.safe_load((config_dir() / "experiment" / f"{name}.yaml").read_text())


def run(name: str, out: Path, lines: list[str] | None = None):
    cfg = experiment_config(spec(name), "smoke")
    progress = ([] if lines is None else lines).append
    results = run_experiment(make_setup(cfg), out, {"experiment": name}, progress)
    return cfg, results, write_outputs(out, results, cfg, {"experiment": name})


def test_hardware_smoke_writes_the_table_and_resumes_without_rerunning(tmp_path):
    lines: list[str] = []
    cfg, results, paths = run("hardware", tmp_path, lines)
    assert [p.name for p in paths] == ["results.json", "table.csv", "hardware.png"]
    table_md = (tmp_path / "hardware.md").read_text()
    assert "| payload_5kg | Explicit | " in table_md and "Success (norm.)" in table_md
    assert "(n=2))" in table_md  # a rate with its interval and trial count
    rows = results["payload_5kg"]
    assert rows["implicit"]["status"] == "not trained"
    assert rows["explicit"]["trials"] == 2 and "trunk_mass_abs_error_kg" in rows["explicit"]
    norm = json.loads((tmp_path / "results.json").read_text())["normalised"]["payload_5kg"]
    assert max(v["distance_m"] for v in norm.values()) == pytest.approx(1.0)
    table = list(csv.DictReader((tmp_path / "table.csv").read_text().splitlines()))
    assert {r["model"] for r in table} == {"No Adaptation", "Explicit", "Oracle", "Implicit"}
    assert len(lines) == 4 and lines[-1].startswith("[") and "4/4" in lines[-1]
    again: list[str] = []
    _, resumed, _ = run("hardware", tmp_path, again)
    assert again == [] and resumed == json.loads(json.dumps(results))  # nothing reran
    seeded = tmp_path / "seeded"  # a new folder started from the published results
    assert seed_partial(seeded / "partial.json", tmp_path) == seeded / "partial.json"
    _, from_published, _ = run("hardware", seeded, again)
    assert again == [] and from_published == resumed


def test_a_rerun_with_a_new_adapter_reruns_only_its_pairs_on_the_same_trials(tmp_path):
    out, adapter = tmp_path / "out", tmp_path / "other_adapter.pt"
    smoke = {**spec("hardware")["smoke"], "models": ["no_adaptation", "explicit"]}
    base = {**spec("hardware"), "smoke": smoke}

    def protocol(spec_: dict) -> dict:  # as the recipe writes it
        return {"experiment": "hardware", "size": "smoke", "config": spec_}

    cfg = experiment_config(base, "smoke")
    first = run_experiment(make_setup(cfg), out, protocol(base), lambda _: None)
    pair = first["payload_5kg"]["explicit"]
    assert pair["source_sha256"]["adapter"] == file_sha256(resolve("adapter_explicit", "adapter"))
    assert pair["commit"] and first["payload_5kg"]["no_adaptation"]["source_sha256"].keys() == {
        "policy"
    }
    state = load_checkpoint(resolve("adapter_explicit", "adapter"))
    torch.save({**state, "note": "the same weights, another file"}, adapter)
    swapped = {**base, "adapters": {"explicit": str(adapter)}}
    lines: list[str] = []
    again = run_experiment(
        make_setup(experiment_config(swapped, "smoke")), out, protocol(swapped), lines.append
    )
    assert "1 saved pairs run again" in lines[0] and len(lines) == 2 and "explicit" in lines[1]
    assert again["payload_5kg"]["no_adaptation"] == first["payload_5kg"]["no_adaptation"]
    rerun = again["payload_5kg"]["explicit"]
    assert rerun["source_sha256"]["adapter"] == file_sha256(adapter)
    assert rerun["trial_returns"] == pair["trial_returns"]  # same weights, same trials
    only = {**base, "smoke": {**smoke, "models": ["no_adaptation"]}}
    alone = run_experiment(
        make_setup(experiment_config(only, "smoke")), out, protocol(only), lines.append
    )
    assert set(alone["payload_5kg"]) == {"no_adaptation"}  # the run's own models ...
    saved = json.loads((out / "partial.json").read_text())["results"]["payload_5kg"]
    assert saved["explicit"] == rerun  # ... while the file keeps the others
    seeded = {**base, "seed": 1}
    with pytest.raises(ValueError, match=r"its trials have seed=2027, this run's 1; use another"):
        run_experiment(
            make_setup(experiment_config(seeded, "smoke")), out, protocol(seeded), lambda _: None
        )


def test_kept_pairs_and_new_ones_come_back_in_the_experiments_order(tmp_path):
    smoke = {**spec("hardware")["smoke"], "conditions": ["fr_leg_0.1", "payload_5kg"]}
    later = {**spec("hardware"), "smoke": {**smoke, "models": ["explicit"]}}
    run_experiment(make_setup(experiment_config(later, "smoke")), tmp_path, {}, lambda _: None)
    both = {**spec("hardware"), "smoke": {**smoke, "models": ["no_adaptation", "explicit"]}}
    lines: list[str] = []
    results = run_experiment(make_setup(experiment_config(both, "smoke")), tmp_path, {},
                             lines.append)  # fmt: skip
    assert len(lines) == 2 and all("no_adaptation" in line for line in lines)  # explicit kept
    assert list(results) == ["fr_leg_0.1", "payload_5kg"]
    assert all(list(rows) == ["no_adaptation", "explicit"] for rows in results.values())


def test_sweeps_smoke_reports_s_rel_per_point(tmp_path):
    _, results, paths = run("sweeps", tmp_path)
    assert set(results) == {"fr_leg_0.1", "trunk_mass_5"} and paths[-1].name == "sweeps.png"
    tables = json.loads((tmp_path / "results.json").read_text())
    rows = results["fr_leg_0.1"]
    model, oracle, na = rows["explicit"], rows["oracle"], rows["no_adaptation"]
    point = tables["s_rel"]["fr_leg_0.1"]["explicit"]  # recomputed here from the written rows
    if oracle["return_ci_low"] > na["return_ci_high"]:
        gap = (model["return"] - na["return"]) / (oracle["return"] - na["return"])
        assert point["status"] == "gap" and point["s_rel"] == pytest.approx(gap)
    else:
        below = oracle["return_ci_high"] < na["return_ci_low"]
        assert point["status"] == ("oracle below" if below else "no gap")
        assert point["s_rel"] is None
    assert point["return"] == model["return"]
    assert set(tables["s_rel_means"]) == {"fr_leg", "trunk_mass"}


def test_abrupt_smoke_splits_at_the_change_and_times_convergence(tmp_path):
    _, results, paths = run("abrupt", tmp_path)
    r = results["payload_change_5kg"]["explicit"]
    assert r["change_s"] == pytest.approx(0.2)
    assert r["after_change"]["episode_s"] == pytest.approx(0.2)
    conv = r["convergence"]
    assert conv["quantity"] == "trunk_mass" and conv["envs"] <= 2
    assert len(conv["estimate_mean"]) == 20 and conv["truth_mean"][-1] > conv["truth_mean"][0]
    assert results["fr_change_0.1"]["explicit"]["convergence"]["quantity"] == "fr_range_width"
    assert "convergence" not in results["fr_change_0.1"]["no_adaptation"]
    assert paths[-1].name == "abrupt.png"


def test_gaits_smoke_through_the_recipe(tmp_path):
    cmd = [
        sys.executable,
        "recipes/evaluate.py",
        "experiment=gaits",
        "size=smoke",
        f"out_dir={tmp_path}",
    ]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    results = json.loads((tmp_path / "results.json").read_text())["results"]
    contact = results["fr_locked"]["explicit"]["foot_contact_trial0"]
    assert len(contact) == 20 and all(len(c) == 4 for c in contact)
    assert (tmp_path / "gaits.png").is_file()
    # the same table and plot as one offline W&B run beside them
    (run,) = (tmp_path / "wandb").glob("offline-run-*")
    (table,) = run.glob("files/media/table/gaits/*.table.json")
    logged = json.loads(table.read_text())
    header = next(csv.reader((tmp_path / "table.csv").read_text().splitlines()))
    assert logged["columns"] == header and len(logged["data"]) == 2  # fr_locked x 2 models
    assert list(run.glob("files/media/images/gaits/gaits_*.png"))


def test_a_bad_wandb_mode_is_refused_before_any_work(tmp_path):
    cmd = [sys.executable, "recipes/evaluate.py", "experiment=gaits", "size=smoke",
           f"out_dir={tmp_path}", "wandb_mode=cloud"]  # fmt: skip
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode != 0 and "wandb_mode='cloud'" in done.stderr
    assert not (tmp_path / "partial.json").exists()


@pytest.mark.parametrize(
    "change, words",
    [
        ({"kind": "sweep"}, ["experiment.kind='sweep'", "hardware"]),
        ({"models": ["oracle", "blind"]}, ["experiment.models='blind'", "no_adaptation"]),
        ({"trials": 0}, ["experiment.trials=0", ">= 1"]),
        ({"num_steps": 1}, ["experiment.num_steps=1"]),
        ({"conditions": []}, ["experiment.conditions=[]"]),
        ({"trails": 3}, ["unknown keys ['trails']"]),
        ({"change_at_s": -1}, ["experiment.change_at_s=-1"]),
        ({"band": {"bogus": 1}}, ["experiment.band={'bogus': 1}", "experiment.band.bogus=1"]),
        ({"band": {"friction": [2, 1]}}, ["experiment.band=", "band.friction=(2.0, 1.0)"]),
        ({"band": "narrow"}, ["experiment.band='narrow'", "null or a mapping"]),
    ],
)
def test_bad_experiment_configs_name_the_key_and_the_value(change, words):
    with pytest.raises(ValueError) as e:
        experiment_config({**spec("hardware"), **change})
    for w in words:
        assert w in str(e.value)


def test_bad_sweeps_and_sizes_are_refused():
    with pytest.raises(ValueError, match=r"experiment.sweeps.fr_leg='0.1'"):
        experiment_config({**spec("sweeps"), "sweeps": {"fr_leg": "0.1"}})
    with pytest.raises(ValueError, match=r"experiment.sweeps='mass'"):
        experiment_config({**spec("sweeps"), "sweeps": {"mass": [1.0]}})
    with pytest.raises(ValueError, match=r"experiment.size='tiny'"):
        experiment_config(spec("sweeps"), "tiny")


def test_all_plans_every_listed_experiment_and_checks_them_before_any_work():
    plan = planned("all", {"experiments": ["hardware", "gaits"], "seed": 7}, "smoke")
    assert list(plan) == ["hardware", "gaits"]
    assert plan["hardware"][1].trials == 2 and plan["gaits"][1].seed == 7  # smoke size, common key
    with pytest.raises(ValueError, match=r"experiment 'sweep' is not one of \['abrupt', 'gaits'"):
        planned("all", {"experiments": ["hardware", "sweep"]}, "full")
    with pytest.raises(ValueError, match=r"experiment.trials=0"):
        planned("all", {"experiments": ["hardware"], "trials": 0}, "full")
    with pytest.raises(ValueError, match=r"experiments=None"):
        planned("all", {}, "full")


def test_a_key_given_on_the_command_line_wins_over_the_smoke_size():
    given = {**spec("hardware"), "trials": 4}  # size=smoke experiment.trials=4
    _, cfg = planned("hardware", given, "smoke")["hardware"]
    assert cfg.trials == 4 and cfg.num_steps == spec("hardware")["smoke"]["num_steps"]
    _, plain = planned("hardware", spec("hardware"), "smoke")["hardware"]
    assert plain.trials == spec("hardware")["smoke"]["trials"]


def test_all_at_smoke_size_through_the_recipe(tmp_path):
    # two of the four (each is tested at smoke size above): the loop, its folders and protocols
    cmd = [sys.executable, "recipes/evaluate.py", "experiment=all", "size=smoke",
           "experiment.experiments=[gaits,hardware]", f"out_dir={tmp_path}",
           "wandb_mode=disabled"]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gaits", "hardware"]
    for name in ("gaits", "hardware"):
        tables = json.loads((tmp_path / name / "results.json").read_text())
        assert tables["protocol"]["experiment"] == name and tables["results"]
        assert tables["protocol"]["size"] == "smoke"


def test_a_sweep_axis_runs_in_one_batch_with_each_points_own_trials(tmp_path):
    sweeps = {"fr_leg": [0.1, 1.0], "trunk_mass": [5.0]}  # fr_leg's two points: one batch
    smoke = {**spec("sweeps")["smoke"], "sweeps": sweeps, "models": ["no_adaptation"]}
    cfg = experiment_config({**spec("sweeps"), "smoke": smoke, "band": None}, "smoke")
    groups = condition_groups(cfg)
    assert [[c.name for c in g] for g in groups] == [["fr_leg_0.1", "fr_leg_1"], ["trunk_mass_5"]]
    full = condition_groups(experiment_config(spec("sweeps")))
    assert [len(g) for g in full] == [11, 11, 13]
    setup = make_setup(cfg)
    lines: list[str] = []
    results = run_experiment(setup, tmp_path, {"experiment": "sweeps"}, lines.append)
    assert len(lines) == 2 and "fr_leg_0.1..fr_leg_1 no_adaptation" in lines[0]
    again = run_group(setup, groups[0], "no_adaptation")  # seeded: the same batch again
    for cond in groups[0]:
        grouped = results[cond.name]["no_adaptation"]
        assert len(grouped["trial_returns"]) == 2
        assert again[cond.name]["trial_returns"] == grouped["trial_returns"]
    assert results["fr_leg_0.1"]["no_adaptation"]["return"] != pytest.approx(
        results["fr_leg_1"]["no_adaptation"]["return"], rel=1e-6
    )  # each block is its own condition, not a copy of the first
