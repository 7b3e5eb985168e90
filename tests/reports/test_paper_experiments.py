"""The paper-experiment sections of docs/results.md, from scripted result files."""

from __future__ import annotations

import json
import math

from embodyrl.reports.paper_experiments import paper_experiment_lines


def row(ret: float, trials: list[float] | None = None, **extra) -> dict:
    base = {"return": ret, "return_ci_low": ret - 1.0, "return_ci_high": ret + 1.0,
            "survival": 1.0, "survival_ci_low": 0.9, "survival_ci_high": 1.0, "trials": 4,
            "time_alive_s": 20.0, "distance_m": 10.0, "heading_deviation_rad": 0.1}  # fmt: skip
    if trials is not None:
        base["trial_returns"] = trials
    return {**base, **extra}


def write(folder, name: str, tables: dict) -> None:
    (folder / name).mkdir(parents=True)
    (folder / name / "results.json").write_text(json.dumps(tables))


def test_missing_experiments_are_said_to_be_missing(tmp_path):
    text = "\n".join(paper_experiment_lines(tmp_path))
    for name in ("hardware", "abrupt", "sweeps", "gaits"):
        assert f"Not yet run at full size (`python recipes/evaluate.py experiment={name}`)" in text


def test_hardware_rows_sit_beside_the_papers_numbers(tmp_path):
    paper = {"payload_5kg": {"explicit": [0.625, 0.769, 0.75, 0.993]}}
    (tmp_path / "paper.json").write_text(json.dumps({"hardware": {"rows": paper}}))
    results = {"payload_5kg": {"explicit": row(5.0), "no_adaptation": row(4.0)}}
    cells = {"survival": 1.0, "time_alive_s": 1.0, "distance_m": 0.5, "heading": math.cos(0.1)}
    norm = {"payload_5kg": {m: cells for m in results["payload_5kg"]}}
    write(tmp_path, "hardware", {"results": results, "normalised": norm, "protocol": {}})
    text = "\n".join(paper_experiment_lines(tmp_path))
    assert "| payload_5kg | Explicit | 1.000 (1.00 [0.90, 1.00]) |" in text
    assert "| 0.500 (10.00 m) |" in text and "0.625 / 0.769 / 0.750 / 0.993 |" in text
    assert "| payload_5kg | No Adaptation |" in text


def test_the_protocol_line_names_every_commit_its_pairs_ran_at_dirty_marks_kept(tmp_path):
    a, b = "a" * 40, "b" * 40 + "-dirty"
    results = {"payload_5kg": {"explicit": row(5.0, commit=b), "no_adaptation": row(4.0, commit=a)}}
    protocol = {"command": "python recipes/evaluate.py experiment=hardware", "commit": b}
    write(tmp_path, "hardware", {"results": results, "normalised": {}, "protocol": protocol})
    text = "\n".join(paper_experiment_lines(tmp_path))
    assert (
        f"at commit `{'b' * 12}-dirty` (its pairs ran at `{'a' * 12}`, `{'b' * 12}-dirty`)" in text
    )


def test_abrupt_settling_against_the_targets(tmp_path):
    traces = {"dt": 0.1, "truth_mean": [0.0] * 3 + [5.0] * 5,  # the mean inside from step 4
              "estimate_mean": [0.0] * 3 + [2.0, 4.5, 5.2, 4.9, 5.0]}  # fmt: skip
    conv = {"quantity": "trunk_mass", "median_s": 0.3, "p90_s": 0.8, "never_settled": 0, "envs": 4,
            **traces}  # fmt: skip
    slow = {**conv, "median_s": 0.3, "p90_s": math.inf, "never_settled": 1,
            "estimate_mean": [0.0] * 8}  # fmt: skip
    after = {"survival": 0.75, "survival_ci_low": 0.3, "survival_ci_high": 0.95, "trials": 4,
             **{k: v for k, v in row(7.0).items() if k.startswith("return")}}  # fmt: skip
    results = {
        "payload": {
            "explicit": row(9.0, alive_at_change=1.0, after_change=after, convergence=conv)
        },
        "fr": {"explicit": row(9.0, alive_at_change=1.0, after_change=after, convergence=slow)},
    }
    write(tmp_path, "abrupt", {"results": results, "protocol": {}})
    text = "\n".join(paper_experiment_lines(tmp_path))
    cells = (  # alive at change: 4 of 4, with its Wilson interval
        "| 1.00 [0.51, 1.00] (n=4) | 0.75 [0.30, 0.95] (n=4) | 7.0 [6.0, 8.0] | trunk_mass "
        "| 0.30 / 0.80 (0 of 4 never) | 0.20 | met |"
    )
    assert f"| payload | Explicit {cells}" in text
    assert "0.30 / never (1 of 4 never) | never | **missed** |" in text


def test_sweeps_give_s_rel_where_there_is_a_gap_and_paired_verdicts(tmp_path):
    base = [10.0, 20.0, 30.0, 40.0]
    results = {
        "fr_leg_0.1": {"no_adaptation": row(25.0, base), "oracle": row(35.0, base),
                       "latent": row(24.0, [b - 1.0 for b in base])},
        "fr_leg_1": {"no_adaptation": row(25.0, base), "oracle": row(25.5, base),
                     "latent": row(25.0, base)},
    }  # fmt: skip
    srel = {"fr_leg_0.1": {"latent": {"status": "gap", "s_rel": -0.1}},
            "fr_leg_1": {"latent": {"status": "no gap", "s_rel": None}}}  # fmt: skip
    means = {"fr_leg": {"latent": {"capped": -0.1, "uncapped": -0.1, "points_with_gap": 1,
                                   "points": 2}}}  # fmt: skip
    write(tmp_path, "sweeps", {"results": results, "s_rel": srel, "s_rel_means": means})
    text = "\n".join(paper_experiment_lines(tmp_path))
    assert "| fr_leg_0.1 | 25.0 [24.0, 26.0] | 35.0 [34.0, 36.0] | -0.10 |" in text
    assert "| fr_leg_1 |" not in text  # no gap: named below the table, not a row
    assert "(or the Oracle below) at the other 1 of 2 points: fr_leg_1." in text
    assert "| axis | Latent: mean S_rel capped / uncapped (points with a gap) |" in text
    assert "| fr_leg | -0.10 / -0.10 (1 of 2) |" in text
    assert "Latent below No Adaptation (paired, 95 % over all 2 points): fr_leg_0.1" in text


def test_a_model_not_trained_is_named_under_the_tables_until_its_pairs_run(tmp_path):
    untrained = {"status": "not trained"}
    results = {"fr_leg_0.1": {"no_adaptation": row(4.0), "implicit": untrained},
               "payload_5kg": {"no_adaptation": row(4.0), "implicit": untrained}}  # fmt: skip
    norm = {c: {"no_adaptation": {"survival": 1.0, "time_alive_s": 1.0, "distance_m": 1.0,
                                  "heading": 1.0}} for c in results}  # fmt: skip
    write(tmp_path, "hardware", {"results": results, "normalised": norm, "protocol": {}})
    text = "\n".join(paper_experiment_lines(tmp_path))
    assert (
        "Not in this experiment's tables (not trained when it ran): "
        "Implicit (`python recipes/ppo_urma.py pipeline=implicit`)." in text
    )
    assert "| Implicit |" not in text
    results["payload_5kg"]["implicit"] = row(3.0)  # one pair run: it is in the table now
    norm["payload_5kg"]["implicit"] = norm["payload_5kg"]["no_adaptation"]
    (tmp_path / "hardware" / "results.json").write_text(
        json.dumps({"results": results, "normalised": norm, "protocol": {}})
    )
    text = "\n".join(paper_experiment_lines(tmp_path))
    assert "Not in this experiment's tables" not in text and "| payload_5kg | Implicit |" in text
