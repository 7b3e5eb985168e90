"""The 15-minute walk study: the commands it runs and its summary of scripted evaluations."""

from pathlib import Path

from experiments.walk_in_15_minutes.study import eval_command, seed_row, summary, train_command


def evaluation(passed: dict[str, bool]) -> dict:
    criteria = {k: {"value": 1.0 if ok else 0.0, "op": ">=", "threshold": 0.5, "passed": ok}
                for k, ok in passed.items()}  # fmt: skip
    return {"criteria": criteria, "results": {"nominal": {"true": {"trials": 100}}}}


def test_a_seed_walks_only_when_every_criterion_passes():
    counters = {"iteration": 96, "frames": 2_359_296, "wall_clock_s": 900.7}
    walking = seed_row(0, evaluation({"a": True, "b": True}), counters)
    standing = seed_row(1, evaluation({"a": True, "b": False}), counters)
    assert walking["criteria_met"] == 2 and standing["criteria_met"] == 1
    assert walking["minutes"] == 15.01 and walking["trials"] == {"nominal": 100}
    assert summary([walking, standing])["walked"] == 1
    assert summary([standing])["walked"] == 0


def test_each_seed_is_make_train_then_the_walking_criteria():
    assert train_command(2) == ["make", "train", "ARGS=seed=2 run_name=walk15_seed2 "
                                "logging.wandb_mode=disabled"]  # fmt: skip
    cmd = eval_command(Path("runs/x/latest.pt"), 2)
    assert "criteria=nominal_commands" in cmd and "eval_conditions=[nominal_commands]" in cmd
    assert "checkpoint=runs/x/latest.pt" in cmd
