"""How a PPO run ends: the binding limit and its ETA, stop criteria, the closing message."""

from __future__ import annotations

import io
import math
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from embodyrl.eval import periodic
from embodyrl.eval.conditions import check_criteria
from embodyrl.modules import URMAConfig, make_urma_actor
from embodyrl.tasks.criteria import WALKING, named_criteria, set_criteria
from embodyrl.tasks.factory import make_env
from embodyrl.training import ppo as ppo_mod
from embodyrl.training.next_steps import finish_message
from embodyrl.training.ppo import PPOTrainer
from embodyrl.training.progress import RunProgress, binding_limit

REPO = Path(__file__).resolve().parents[2]
QUICK = ["preset=smoke", "logging.wandb_mode=disabled", "threads=1"]
CRITERIA = ["eval.criteria=nominal_commands"]


def make_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        return compose("ppo_urma", overrides=[*QUICK, *overrides])


class MeetsAt:
    """An evaluator whose criteria pass from iteration ``at`` on."""

    def __init__(self, at: int) -> None:
        self.at, self.calls = at, []

    def __call__(self, policy, iteration: int):
        self.calls.append(iteration)
        return {periodic.CRITERIA_MET: float(iteration >= self.at)}, {}


def test_the_binding_limit_is_whichever_ends_the_run_first():
    # 10 min cap, 4 min spent: 6 min left; 1M frames left at 1000 frames/s: 1000 s left.
    assert binding_limit(0, 240.0, 1_000_000, 10.0, 1000.0) == ("time", 0.4, 360.0)
    kind, fraction, eta = binding_limit(900_000, 240.0, 1_000_000, 10.0, 1000.0)
    assert (kind, fraction, eta) == ("frames", 0.9, 100.0)
    assert binding_limit(0, 0.0, 100, None, None)[0::2] == ("frames", math.inf)
    assert binding_limit(0, 30.0, 100, 1.0, None) == ("time", 0.5, 30.0)  # rate unknown yet
    assert binding_limit(150, 0.0, 100, None, 10.0) == ("frames", 1.0, 0.0)


def test_the_bar_names_the_time_cap_when_it_binds():
    out = io.StringIO()
    bar = RunProgress(30_000_000, 15.0, frames=0, wall_s=0.0, file=out)
    bar.update(24_576, 450.0, it=1, ret="-")
    bar.close()
    text = out.getvalue()
    assert "time cap 15 min" in text and "07:30<07:30 left, 55 frames/s" in text and "ret=-" in text
    out = io.StringIO()
    bar = RunProgress(1000, None, frames=0, wall_s=0.0, file=out)
    bar.update(500, 1.0)
    assert "1,000 frames" in out.getvalue() and "50%" in out.getvalue()


def test_the_walking_criteria_are_the_nominal_sets_and_unknown_sets_are_named():
    walking = set_criteria(WALKING)
    assert set(walking) == {"nominal_forward", "nominal_lateral", "nominal_turning", "nominal"}
    assert walking["nominal"] == {"tracking_xy": ">= 0.7"}
    assert all(rules.get("survival") == ">= 0.95" for c, rules in walking.items() if c != "nominal")
    with pytest.raises(ValueError, match="'hardware' has no criteria.*nominal_commands"):
        set_criteria("hardware")
    with pytest.raises(ValueError, match="'nope' has no criteria"):
        set_criteria("nope")
    assert named_criteria(WALKING) == walking  # criteria=nominal_commands on the command line
    assert set_criteria("nominal_policy") == walking  # the nominal card names the walking set
    assert named_criteria({"nominal": {"survival": ">= 0.5"}}) == {
        "nominal": {"survival": ">= 0.5"}
    }
    assert named_criteria(None) is None


def test_stop_at_criteria_needs_criteria_to_stop_on(tmp_path):
    with pytest.raises(ValueError, match="stop_at_criteria=True.*eval.criteria"):
        PPOTrainer(make_cfg("stop_at_criteria=true"), tmp_path)
    with pytest.raises(ValueError, match="eval.criteria='nope'.*no criteria"):
        periodic.PeriodicEvaluator({"criteria": "nope"}, {}, 0)


def test_a_run_stops_at_the_first_evaluation_that_meets_its_criteria(tmp_path, capsys):
    cfg = make_cfg(*CRITERIA, "stop_at_criteria=true", "eval.every=1")
    evaluator = MeetsAt(2)
    trainer = PPOTrainer(cfg, tmp_path, evaluator)
    trainer.train()
    assert evaluator.calls == [1, 2] and trainer.counters["iteration"] == 2
    assert trainer.stop_reason() == "criteria"
    met = trainer.counters["criteria_met"]
    assert met["iteration"] == 2 and met["frames"] == 2 * 64 and met["wall_clock_s"] > 0
    err = capsys.readouterr().err
    assert "nan" not in err and "ret=" in err  # smoke: no episode ends in the first batches


def test_without_stop_at_criteria_the_run_goes_on_and_records_when_they_were_met(tmp_path):
    trainer = PPOTrainer(make_cfg(*CRITERIA, "eval.every=1"), tmp_path, MeetsAt(2))
    trainer.train()
    assert trainer.counters["iteration"] == 3 and trainer.stop_reason() == "frames"
    assert trainer.counters["criteria_met"]["iteration"] == 2


def test_the_evaluator_checks_its_criteria_on_the_sets_conditions():
    assert periodic.CRITERIA_MET == ppo_mod.CRITERIA_MET
    cfg = {"criteria": "nominal_commands", "num_envs": 2, "steps": 5, "every": 1}
    evaluator = periodic.PeriodicEvaluator(cfg, {}, 0)
    assert [c.name for c in evaluator.conditions] == [
        "nominal",
        "nominal_forward",
        "nominal_lateral",
        "nominal_turning",
    ]
    env = make_env(2, 0, {}, None)
    actor = make_urma_actor(URMAConfig.for_env(env.observation_spec), spec=env.action_spec)
    metrics, _ = evaluator(actor, 1)
    walking = set_criteria(WALKING)
    results = {
        c: {"true": {m: metrics[periodic_key(c, m)] for m in rules}} for c, rules in walking.items()
    }
    verdicts = check_criteria(results, walking)
    passed = sum(v["passed"] for v in verdicts.values())
    assert metrics["eval/criteria_passed"] == passed
    assert metrics[periodic.CRITERIA_MET] == float(passed == len(verdicts))


def periodic_key(condition: str, metric: str) -> str:
    return f"eval/{metric}" if condition == periodic.BASELINE else f"eval/{condition}/{metric}"


def test_the_closing_message_says_why_and_what_to_run_next():
    counters = {"iteration": 120, "frames": 2_949_120, "wall_clock_s": 900.0}
    met = {"iteration": 100, "frames": 2_457_600, "wall_clock_s": 760.0}
    text = finish_message("runs/x/checkpoints/latest.pt", "time", counters, WALKING)
    assert text.startswith("Stopped at the time cap") and "not met yet" in text
    for command in (
        "play.py policy=",
        "evaluate_locomotion.py checkpoint=",
        "resume=",
        "init_from=",
    ):
        assert command + "runs/x/checkpoints/latest.pt" in text
    assert "stop_at_criteria=false" not in text and "max_minutes=<more minutes>" in text
    assert "eval_conditions=[nominal_commands] criteria=nominal_commands" in text  # its criteria
    frames = finish_message("p.pt", "frames", counters)
    assert frames.startswith("Stopped at total_frames") and "total_frames=<more frames>" in frames
    done = finish_message("p.pt", "criteria", {**counters, "criteria_met": met}, WALKING, True)
    assert "met the nominal_commands criteria at iteration 100, 2,457,600 frames, 12.7 min" in done
    assert "stop_at_criteria=false" in done


def test_make_train_is_the_nominal_preset_with_both_stops():
    make = (REPO / "Makefile").read_text()
    assert "recipes/ppo_urma.py preset=nominal $(ARGS)" in make
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        cfg = compose("ppo_urma", overrides=["preset=nominal", "num_envs=512"])
    assert cfg.max_minutes == 15 and cfg.stop_at_criteria and cfg.eval.criteria == WALKING
    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        assert compose("ppo_urma").max_minutes == 15  # the recipe's own default cap


def test_a_set_naming_another_sets_criteria_gets_them_and_a_loop_is_refused(tmp_path):
    (tmp_path / "rules.yaml").write_text("criteria:\n  nominal: {survival: '>= 0.5'}\n")
    (tmp_path / "card.yaml").write_text("criteria: rules\n")
    (tmp_path / "a.yaml").write_text("criteria: b\n")
    (tmp_path / "b.yaml").write_text("criteria: a\n")
    assert set_criteria("card", tmp_path) == {"nominal": {"survival": ">= 0.5"}}
    with pytest.raises(ValueError, match="'a' has no criteria"):
        set_criteria("a", tmp_path)
