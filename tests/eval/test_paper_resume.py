"""Which saved pairs a rerun keeps: the same files, or files converted into today's (the same
weights); everything else reruns, and other models' pairs stay as saved."""

from __future__ import annotations

import json

from embodyrl.eval.paper.resume import TRIALS, saved_pairs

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
