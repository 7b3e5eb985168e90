"""The adaptation report on synthetic evaluations with known numbers: the share of the gap
closed, "no gap" where the Oracle and No Adaptation intervals overlap (left out of the mean),
evaluations of other trials refused by field, the targets' verdicts, the rendered lines and
the recipe writing adaptation.json."""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import pytest

from embodyrl.reports.adaptation import (
    GAP,
    NO_GAP,
    ORACLE_BELOW,
    combine,
    gap_status,
    is_hard,
)
from embodyrl.reports.adaptation_table import adaptation_lines
from embodyrl.reports.results_doc import artifact_sections

ROOT = Path(__file__).resolve().parents[2]


def verdict(target: dict) -> dict:
    """A survival target's value and verdict (without its interval)."""
    return {k: target[k] for k in ("value", "passed")}


def row(ret: float, survival: float = 1.0, half: float = 2.0) -> dict:
    return {
        "trials": 100,
        "episode_s": 20.0,
        "survival": survival,
        "survival_ci_low": max(0.0, survival - 0.05),
        "survival_ci_high": min(1.0, survival + 0.05),
        "return": ret,
        "return_ci_low": ret - half,
        "return_ci_high": ret + half,
        "distance_m": ret / 6,
        "distance_m_ci_low": ret / 6 - 0.5,
        "distance_m_ci_high": ret / 6 + 0.5,
        "commanded_distance_m": 10.0,
        "heading_deviation_rad": 0.2,
        "heading_deviation_rad_ci_low": 0.1,
        "heading_deviation_rad_ci_high": 0.3,
        "joint_speed_p99": 9.0,  # not a row metric of the report
    }


CONDITIONS = {
    name: {"name": name, "command": {"vx": 0.5, "vy": 0.0, "yaw_rate": 0.0}}
    for name in ("nominal_forward", "fr_leg_0.3", "payload_5kg", "fl_locked")
}
PROTOCOL = {
    "commit": "abc",
    "checkpoint": "artifacts/p/policy.pt",
    "checkpoint_md5": "0" * 32,
    "trials": 100,
    "seed": 123,
    "band": {"friction": [0.7, 1.3]},
    "failure": {"joint_speed_limit": 15.0},
    "conditions": CONDITIONS,
    "episode_s": 20.0,
}
# condition: (Oracle, No Adaptation) returns
BASE_RETURNS = {
    "nominal_forward": (60.0, 59.0),  # intact robot: no gap, not hard
    "fr_leg_0.3": (60.0, 40.0),
    "payload_5kg": (42.0, 40.0),  # intervals overlap: no gap
    "fl_locked": (30.0, 10.0),
}
EXPLICIT = {
    "nominal_forward": row(58.0),
    "fr_leg_0.3": row(55.0),  # S = 0.75
    "payload_5kg": row(41.0, survival=0.9),
    "fl_locked": row(28.0),  # S = 0.9
}
LATENT = {
    "nominal_forward": row(59.5),
    "fr_leg_0.3": row(50.0, survival=0.85),  # S = 0.5
    "payload_5kg": row(30.0, survival=0.7),  # below No Adaptation beyond its interval
    "fl_locked": row(7.0),  # S = -0.15, CI high 9 >= NA CI low 8: within the interval
}


def base_eval() -> dict:
    results = {c: {"true": row(o), "nominal": row(n)} for c, (o, n) in BASE_RETURNS.items()}
    return {"protocol": copy.deepcopy(PROTOCOL), "results": results}


def adapter_eval(rows: dict, md5: str) -> dict:
    protocol = {
        **copy.deepcopy(PROTOCOL),
        "descriptions": ["adaptive"],
        "adapter": {"checkpoint": "x/best.pt", "checkpoint_md5": md5, "config": {"window": 20}},
    }
    return {"protocol": protocol, "results": {c: {"adaptive": s} for c, s in rows.items()}}


def adapters() -> dict:
    return {"explicit": adapter_eval(EXPLICIT, "e" * 32), "latent": adapter_eval(LATENT, "l" * 32)}


def test_share_of_the_gap_closed_and_no_gap():
    data = combine(base_eval(), adapters())
    json.dumps(data)  # JSON-able
    fr = data["conditions"]["fr_leg_0.3"]
    assert fr["gap"]["status"] == GAP
    assert fr["share_closed"] == {"explicit": pytest.approx(0.75), "latent": pytest.approx(0.5)}
    assert list(fr["rows"]) == ["true", "explicit", "latent", "nominal"]
    assert "joint_speed_p99" not in fr["rows"]["true"]
    payload = data["conditions"]["payload_5kg"]
    assert payload["gap"]["status"] == NO_GAP
    assert payload["share_closed"] == {"explicit": None, "latent": None}
    assert data["conditions"]["fl_locked"]["share_closed"]["explicit"] == pytest.approx(0.9)
    assert data["protocol"]["hard_conditions"] == ["fr_leg_0.3", "payload_5kg", "fl_locked"]
    mean = data["targets"]["explicit"]["mean_share_closed"]
    assert mean["conditions"] == ["fr_leg_0.3", "fl_locked"]  # payload (no gap) left out
    assert mean["value"] == pytest.approx((0.75 + 0.9) / 2) == mean["uncapped"]
    assert data["protocol"]["adapters"]["latent"]["adapter"]["checkpoint_md5"] == "l" * 32
    assert data["protocol"]["seed"] == 123


def test_gap_status_and_hard_conditions():
    assert gap_status(row(60.0), row(40.0)) == GAP
    assert gap_status(row(43.0), row(40.0)) == NO_GAP  # 41 < 42: the intervals overlap
    assert gap_status(row(30.0), row(40.0)) == ORACLE_BELOW
    # Closed intervals that touch overlap: [42, 46] and [38, 42] share 42, so no gap either way.
    assert gap_status(row(44.0), row(40.0)) == NO_GAP
    assert gap_status(row(36.0), row(40.0)) == NO_GAP
    assert not is_hard("nominal") and not is_hard("nominal_turning")
    assert is_hard("fr_leg_0.1") and is_hard("rr_locked") and is_hard("payload_2.5kg")


def test_targets_verdicts():
    targets = combine(base_eval(), adapters())["targets"]
    explicit, latent = targets["explicit"], targets["latent"]
    assert explicit["mean_share_closed"]["passed"]  # 0.825 >= 0.8
    assert explicit["survival"]["passed"]  # 1.0 and 0.9
    assert explicit["never_below_no_adaptation"] == {"violations": [], "passed": True}
    # each survival verdict carries the rate's interval and trial count for the report
    assert {"survival_ci_low", "survival_ci_high", "trials"} <= set(
        explicit["survival"]["conditions"]["fr_leg_0.3"]
    )
    assert latent["mean_share_closed"]["value"] == pytest.approx((0.5 - 0.15) / 2)
    assert not latent["mean_share_closed"]["passed"]
    assert verdict(latent["survival"]["conditions"]["fr_leg_0.3"]) == {
        "value": 0.85,
        "passed": True,
    }
    assert verdict(latent["survival"]["conditions"]["payload_5kg"]) == {
        "value": 0.7,
        "passed": False,
    }
    assert not latent["survival"]["passed"]
    violations = latent["never_below_no_adaptation"]["violations"]
    assert [v["condition"] for v in violations] == ["payload_5kg"]  # not fl_locked (within)
    assert violations[0]["return_ci_high"] == 32.0
    assert violations[0]["no_adaptation_return_ci_low"] == 38.0
    assert not latent["never_below_no_adaptation"]["passed"]


def test_a_share_above_one_is_capped_in_the_verdict():
    """Beating the Oracle on FL locked (S = 1.9) must not make up for FR 0.3 (S = 0.3)."""
    base, ad = base_eval(), adapters()
    ad["explicit"]["results"]["fr_leg_0.3"]["adaptive"] = row(46.0)  # S = 0.3 (gap 40 -> 60)
    ad["explicit"]["results"]["fl_locked"]["adaptive"] = row(48.0)  # S = 1.9 (gap 10 -> 30)
    mean = combine(base, ad)["targets"]["explicit"]["mean_share_closed"]
    assert mean["uncapped"] == pytest.approx((0.3 + 1.9) / 2)  # 1.1: would pass
    assert mean["value"] == pytest.approx((0.3 + 1.0) / 2) and not mean["passed"]


def test_without_a_gap_anywhere_the_mean_is_undefined_and_fails():
    base = base_eval()
    for rows in base["results"].values():
        rows["true"] = row(rows["nominal"]["return"] + 1.0)
    t = combine(base, adapters())["targets"]["explicit"]["mean_share_closed"]
    assert t["value"] is None and not t["passed"] and t["conditions"] == []


@pytest.mark.parametrize(
    ("field", "value", "shown"),
    [
        ("seed", 7, "protocol.seed is 7, the base evaluation's is 123"),
        ("checkpoint_md5", "f" * 32, f"protocol.checkpoint_md5 is '{'f' * 32}'"),
        ("trials", 50, "protocol.trials is 50"),
        ("band", None, "protocol.band is None"),
        ("failure", {"joint_speed_limit": None}, "protocol.failure is"),
        ("episode_s", 10.0, "protocol.episode_s is 10.0"),
    ],
)
def test_other_trials_are_refused_naming_the_field(field, value, shown):
    evals = adapters()
    evals["latent"]["protocol"][field] = value
    with pytest.raises(ValueError, match=rf"latent evaluation: {shown}.*not the same trials"):
        combine(base_eval(), evals)


def test_another_condition_config_is_refused():
    evals = adapters()
    evals["explicit"]["protocol"]["conditions"]["fr_leg_0.3"]["joint_limit_scale"] = {"FR": 0.1}
    with pytest.raises(ValueError, match=r"explicit evaluation: protocol.conditions.fr_leg_0.3"):
        combine(base_eval(), evals)


def test_only_conditions_present_in_all_are_compared():
    evals = adapters()
    del evals["latent"]["results"]["fl_locked"]
    data = combine(base_eval(), evals)
    assert list(data["conditions"]) == ["nominal_forward", "fr_leg_0.3", "payload_5kg"]
    assert data["protocol"]["dropped_conditions"] == ["fl_locked"]
    with pytest.raises(ValueError, match="reserved"):
        combine(base_eval(), {"nominal": adapter_eval(EXPLICIT, "e" * 32)})


def test_an_adaptable_row_is_compared_like_an_adapter():
    # descriptions=[adaptable]: the ceiling of an explicit adapter, on the same trials.
    ceiling = {"protocol": copy.deepcopy(PROTOCOL), "results": {}}
    ceiling["results"] = {c: {"adaptable": row(o - 1.0)} for c, (o, _) in BASE_RETURNS.items()}
    data = combine(base_eval(), {"explicit_ceiling": ceiling, **adapters()})
    share = data["conditions"]["fr_leg_0.3"]["share_closed"]["explicit_ceiling"]
    assert share == pytest.approx((59.0 - 40.0) / (60.0 - 40.0))
    del ceiling["results"]["fl_locked"]["adaptable"]  # neither row: the condition is dropped
    assert combine(base_eval(), {"explicit_ceiling": ceiling})["protocol"][
        "dropped_conditions"
    ] == ["fl_locked"]
    with pytest.raises(ValueError, match="reserved"):
        combine(base_eval(), {"adaptable": ceiling})


def test_lines_render_rows_shares_and_verdicts():
    lines = adaptation_lines(combine(base_eval(), adapters()))
    text = "\n".join(lines)
    assert (
        "| fr_leg_0.3 | Explicit | 1.00 [0.95, 1.00] (n=100) | 55.0 ± 2.0 | 9.17 ± 0.50 |" in text
    )
    assert "| fr_leg_0.3 | yes | 60.0 ± 2.0 | 40.0 ± 2.0 | 20.0 | 0.75 | 0.50 |" in text
    assert "| payload_5kg | yes | 42.0 ± 2.0 | 40.0 ± 2.0 | no gap | no gap; R 41.0 |" in text
    assert "- Explicit, closes >= 80% of the gap on the hard conditions: PASS (mean S 0.82" in text
    assert (
        "- Latent, survives >= 80% on fr_leg_0.3 and payload_5kg: **FAIL** (fr_leg_0.3 0.85" in text
    )
    assert "payload_5kg: return 30.0 (CI high 32.0) < No Adaptation 40.0 (CI low 38.0)" in text


def test_recipe_writes_adaptation_json_that_results_doc_renders(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "recipes"))
    import adaptation_report

    paths = {"base": tmp_path / "base.json"}
    paths["base"].write_text(json.dumps(base_eval()))
    argv = ["adaptation_report.py", "--base", str(paths["base"])]
    for label, ev in adapters().items():
        paths[label] = tmp_path / f"{label}.json"
        paths[label].write_text(json.dumps(ev))
        argv += ["--adapter", f"{label}={paths[label]}"]
    out = tmp_path / "adaptation" / "adaptation.json"
    monkeypatch.setattr(sys, "argv", [*argv, "--out", str(out)])
    adaptation_report.main()
    data = json.loads(out.read_text())
    assert data["conditions"]["fr_leg_0.3"]["share_closed"]["explicit"] == pytest.approx(0.75)
    assert data["protocol"]["base"]["path"] == str(paths["base"])
    assert len(data["protocol"]["adapters"]["explicit"]["md5"]) == 32
    section = artifact_sections(out.parent)["adaptation:adaptation"]
    assert "### Share of the Oracle - No Adaptation gap in return closed" in section


def test_each_target_passes_at_its_threshold():
    """The targets read ">= 0.8" and "CI high >= No Adaptation's CI low": equality passes."""
    base, ad = base_eval(), adapters()
    rows = ad["explicit"]["results"]
    rows["fr_leg_0.3"]["adaptive"] = row(56.0, survival=0.8)  # S = 16 / 20 = 0.8
    rows["fl_locked"]["adaptive"] = row(26.0)  # S = 16 / 20 = 0.8
    rows["payload_5kg"]["adaptive"] = row(36.0, survival=0.8)  # CI high 38 = NA's CI low 38
    targets = combine(base, ad)["targets"]["explicit"]
    assert targets["mean_share_closed"]["value"] == 0.8 and targets["mean_share_closed"]["passed"]
    assert verdict(targets["survival"]["conditions"]["payload_5kg"]) == {
        "value": 0.8,
        "passed": True,
    }
    assert targets["survival"]["passed"]
    assert targets["never_below_no_adaptation"] == {"violations": [], "passed": True}


def test_a_survival_condition_not_evaluated_fails_its_target():
    base, ad = base_eval(), adapters()
    for ev in (base, *ad.values()):
        del ev["results"]["payload_5kg"]
    data = combine(base, ad)
    survival = data["targets"]["explicit"]["survival"]
    assert survival["conditions"]["payload_5kg"] == {"value": None, "passed": False}
    assert verdict(survival["conditions"]["fr_leg_0.3"]) == {"value": 1.0, "passed": True}
    assert not survival["passed"]
    assert "payload_5kg not evaluated" in "\n".join(adaptation_lines(data))


def test_an_inference_conversion_of_the_base_checkpoint_is_the_same_policy():
    evals = adapters()
    base_md5 = base_eval()["protocol"]["checkpoint_md5"]
    evals["latent"]["protocol"]["checkpoint_md5"] = "c" * 32
    evals["latent"]["protocol"]["policy_md5s"] = ["c" * 32, base_md5]
    assert set(combine(base_eval(), evals)["protocol"]["adapters"]) == {"explicit", "latent"}


def test_a_conversion_of_other_weights_is_refused():
    evals = adapters()
    evals["latent"]["protocol"]["checkpoint_md5"] = "c" * 32
    evals["latent"]["protocol"]["policy_md5s"] = ["c" * 32, "d" * 32]
    with pytest.raises(ValueError, match=r"latent evaluation: protocol.checkpoint_md5 is 'c+'"):
        combine(base_eval(), evals)


def oracle_eval(offset: float = -4.0) -> dict:
    """descriptions=[adaptable] on the base's trials: the Oracle of the adapters' columns."""
    results = {c: {"adaptable": row(o + offset)} for c, (o, _) in BASE_RETURNS.items()}
    return {"protocol": copy.deepcopy(PROTOCOL), "results": results}


def test_the_oracle_of_the_adapters_columns_sets_the_gap_and_all_truth_is_a_reference_row():
    data = combine(base_eval(), adapters(), oracle_eval=oracle_eval())
    fr = data["conditions"]["fr_leg_0.3"]
    assert data["oracle"] == "adaptable" and fr["gap"]["oracle_return"] == 56.0
    assert fr["share_closed"]["explicit"] == pytest.approx((55.0 - 40.0) / (56.0 - 40.0))
    assert list(fr["rows"]) == ["adaptable", "true", "explicit", "latent", "nominal"]
    text = "\n".join(adaptation_lines(data))
    assert "| fr_leg_0.3 | Oracle | " in text and "| fr_leg_0.3 | Oracle (all) | " in text
    assert "| fr_leg_0.3 | yes | 56.0 ± 2.0 | 40.0 ± 2.0 | 16.0 |" in text
    assert "told the truth in the adapters' columns" in text
    assert combine(base_eval(), adapters())["oracle"] == "true"  # without it: the true row


def test_an_oracle_evaluation_of_other_trials_or_without_the_condition_is_refused_or_dropped():
    other = oracle_eval()
    other["protocol"]["seed"] = 9
    with pytest.raises(ValueError, match=r"oracle evaluation: protocol.seed is 9"):
        combine(base_eval(), adapters(), oracle_eval=other)
    partial = oracle_eval()
    del partial["results"]["fl_locked"]
    data = combine(base_eval(), adapters(), oracle_eval=partial)
    assert data["protocol"]["dropped_conditions"] == ["fl_locked"]
