"""Which saved pairs a rerun keeps: the same files, or files converted into today's (the same
weights); everything else reruns, and other models' pairs stay as saved."""

from __future__ import annotations

import json

import pytest

from embodyrl.eval.paper.config import experiment_config
from embodyrl.eval.paper.resume import TRIALS, saved_pairs, seed_partial, seed_sources, trial_config

TRIALS_CFG = {"seed": 2027, "trials": 4}


def saved(tmp_path, results):
    path = tmp_path / "partial.json"
    path.write_text(json.dumps({TRIALS: TRIALS_CFG, "results": results}))
    return path


def test_a_pair_run_on_the_training_checkpoint_is_kept_for_its_conversion(tmp_path):
    path = saved(tmp_path, {"c": {
        "explicit": {"source_sha256": {"policy": "p", "adapter": "train"}, "return": 1.0},
        "latent": {"source_sha256": {"policy": "p", "adapter": "other"}, "return": 2.0},
        "oracle": {"source_sha256": {"policy": "p"}, "return": 3.0},
    }})  # fmt: skip
    now = {"explicit": {"policy": "p", "adapter": "inference"}, "latent": {"policy": "p",
           "adapter": "new"}}  # fmt: skip
    aliases = {"inference": {"inference", "train"}, "new": {"new"}, "p": {"p"}}
    kept, others, rerun = saved_pairs(path, TRIALS_CFG, now, aliases)
    assert kept == {"c": {"explicit": {"source_sha256": {"policy": "p", "adapter": "train"},
                                       "return": 1.0}}}  # fmt: skip
    assert rerun == 1  # latent's adapter is another file with other weights
    assert others == {"c": {"oracle": {"source_sha256": {"policy": "p"}, "return": 3.0}}}


def test_without_aliases_only_identical_files_are_kept(tmp_path):
    path = saved(tmp_path, {"c": {
        "explicit": {"source_sha256": {"policy": "p", "adapter": "train"}},
        "no_adaptation": {"source_sha256": {"policy": "p"}},
        "implicit": {"status": "not trained", "source_sha256": {}},
    }})  # fmt: skip
    now = {"explicit": {"policy": "p", "adapter": "inference"}, "no_adaptation": {"policy": "p"},
           "implicit": {}}  # fmt: skip
    kept, _, rerun = saved_pairs(path, TRIALS_CFG, now)
    assert set(kept["c"]) == {"no_adaptation", "implicit"} and rerun == 1


def published(tmp_path, **extra):
    folder = tmp_path / "published"
    folder.mkdir(parents=True)
    spec = {"kind": "hardware", "trials": 3, "conditions": ["payload_5kg"]}
    doc = {"protocol": {"size": "full", "config": spec}, "results": {"payload_5kg": {}}, **extra}
    (folder / "results.json").write_text(json.dumps(doc))
    return folder, trial_config(experiment_config(spec))


def test_a_folder_starts_from_published_results_with_their_trials(tmp_path):
    folder, trials = published(tmp_path)  # written before results recorded their trials
    partial = tmp_path / "out" / "partial.json"
    assert seed_partial(partial, folder) == partial
    saved = json.loads(partial.read_text())
    assert saved[TRIALS] == json.loads(json.dumps(trials)) and saved["results"] == {
        "payload_5kg": {}
    }
    partial.write_text("{}")  # a run under way is never overwritten
    assert seed_partial(partial, folder / "results.json") is None and partial.read_text() == "{}"
    recorded, _ = published(tmp_path / "b", trials={"seed": 5})
    seed_partial(tmp_path / "c.json", recorded)
    assert json.loads((tmp_path / "c.json").read_text())[TRIALS] == {"seed": 5}


def test_seeding_refuses_what_holds_no_pairs(tmp_path):
    with pytest.raises(FileNotFoundError, match="seed_from=.*not found"):
        seed_partial(tmp_path / "p.json", tmp_path / "nowhere")
    (tmp_path / "encoders.json").write_text(json.dumps({"variants": {}}))
    with pytest.raises(ValueError, match="not an evaluation experiment's results"):
        seed_partial(tmp_path / "p.json", tmp_path / "encoders.json")
    with pytest.raises(ValueError, match="identification trains"):
        seed_sources("artifacts/paper_eval", [], every=True)
    with pytest.raises(FileNotFoundError, match="no results.json for abrupt"):
        seed_sources(str(tmp_path), ["abrupt"], every=True)
    folder, _ = published(tmp_path)
    assert seed_sources(str(folder), ["hardware"], every=False) == {"hardware": folder}
    assert seed_sources(None, ["hardware"], every=False) == {}
