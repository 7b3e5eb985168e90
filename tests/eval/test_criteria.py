"""check_criteria on results with known answers: passes, failures, undefined values, errors."""

from __future__ import annotations

import pytest

from embodyrl.eval.conditions import check_criteria, parse_rule
from embodyrl.eval.locomotion import evaluate_policy
from tests.eval.scripted_robot import ScriptedRobot, still_policy

CRITERIA = {
    "walker": {"survival": ">= 0.8", "progress_speed": [">=", 0.25]},
    "faller": {"survival": ">= 0.8", "time_to_failure_s": "> 0.1"},
    "not_evaluated": {"survival": ">= 0.8"},
}


def results():
    def robot(fall):
        return ScriptedRobot([[0.5, 0, 0]] * 2, [[0.5, 0]] * 2, [0.0] * 2, fall_step=fall)

    walker = evaluate_policy(robot([None, None]), still_policy())
    faller = evaluate_policy(robot([3, None]), still_policy())
    return {"walker": {"true": walker}, "faller": {"true": faller, "nominal": faller}}


def test_verdicts_carry_value_threshold_and_outcome():
    verdicts = check_criteria(results(), CRITERIA)
    assert set(verdicts) == {
        "walker/survival",
        "walker/progress_speed",
        "faller/survival",
        "faller/time_to_failure_s",
    }  # conditions not evaluated are left out
    assert verdicts["walker/survival"] == {
        "value": 1.0,
        "op": ">=",
        "threshold": 0.8,
        "passed": True,
    }
    assert verdicts["walker/progress_speed"]["passed"]  # 0.5 m/s straight ahead
    assert verdicts["faller/survival"]["value"] == 0.5 and not verdicts["faller/survival"]["passed"]
    assert verdicts["faller/time_to_failure_s"]["value"] == pytest.approx(0.04)
    assert not verdicts["faller/time_to_failure_s"]["passed"]


def test_an_undefined_value_fails_and_a_missing_metric_is_an_error():
    res = results()
    verdicts = check_criteria(res, {"walker": {"time_to_failure_s": "> 0"}})  # nobody failed
    assert verdicts["walker/time_to_failure_s"] == {
        "value": None,
        "op": ">",
        "threshold": 0.0,
        "passed": False,
    }
    with pytest.raises(ValueError, match="criterion walker.speed: no such metric"):
        check_criteria(res, {"walker": {"speed": ">= 1"}})
    assert check_criteria(res, {"walker": {"survival": ">= 0.8"}}, description="nominal") == {}


@pytest.mark.parametrize("rule", ["=> 0.8", ">= fast", [">="], "0.8"])
def test_bad_rules_are_clear_errors(rule):
    with pytest.raises(ValueError, match="criterion c.m="):
        parse_rule("c.m", rule)
