"""The paper's experiments as one command (docs/evaluation.md, "The paper's experiments").

python recipes/evaluate.py experiment=sweeps       # FR / all-legs scale, trunk mass; S_rel
python recipes/evaluate.py experiment=abrupt       # changes at 5 s; convergence time
python recipes/evaluate.py experiment=hardware     # the paper's table, in simulation
python recipes/evaluate.py experiment=gaits        # foot-contact timelines
python recipes/evaluate.py experiment=identification  # Table I and RMSE against T (trains adapters)
python recipes/evaluate.py experiment=all          # all five, each into out_dir/<name>
python recipes/evaluate.py experiment=hardware size=smoke   # tiny, for tests

The experiment's settings are checked before any work; results go to ``out_dir`` with a
``partial.json`` after every (condition, model) pair (identification: after every adapter),
so the same command resumes. ``seed_from=artifacts/paper_eval/hardware`` starts a new out_dir from
the published pairs: only models whose files differ (or that it adds) run.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.config_utils import to_plain
from embodyrl.eval.paper.outputs import write_outputs
from embodyrl.eval.paper.resume import seed_partial, seed_sources
from embodyrl.eval.paper.run import PARTIAL, make_setup, run_experiment
from embodyrl.eval.paper.suite import ALL, planned
from embodyrl.eval.paper.wandb_log import check_mode, log_experiment
from embodyrl.provenance import git_commit
from embodyrl.reports.identification import write_identification
from embodyrl.training.identification import KIND, identification_config, run_identification
from embodyrl.training.pipeline import refuse_keys_the_recipe_lacks


@hydra.main(config_path="../configs", config_name="evaluate", version_base="1.3")
@exit_on_bad_input
def main(cfg: DictConfig) -> None:
    refuse_keys_the_recipe_lacks(to_plain(cfg), "evaluate")
    name = HydraConfig.get().runtime.choices["experiment"]
    checkers = {KIND: identification_config}  # the one kind that trains (adapters), not evaluates
    plan = planned(name, to_plain(cfg.experiment), cfg.size, checkers)  # all checked first
    check_mode(cfg.wandb_mode)
    root = Path(cfg.out_dir or f"runs/evaluate/{name}_{cfg.size}")
    evaluated = [n for n, (spec, _) in plan.items() if spec.get("kind") != KIND]  # not trained
    seeds = seed_sources(cfg.seed_from, evaluated, name == ALL)  # checked before any work too
    for exp_name, (spec, exp) in plan.items():
        out_dir = root / exp_name if name == ALL else root
        if name == ALL:
            print(f"== {exp_name} -> {out_dir}")
        protocol = {"experiment": exp_name, "size": cfg.size, "config": spec}
        commit = git_commit()  # the code that runs, read before the (long) run
        trains = spec.get("kind") == KIND
        if trains:
            results = run_identification(exp, out_dir)
        else:
            if exp_name in seeds and seed_partial(out_dir / PARTIAL, seeds[exp_name]):
                print(f"{out_dir / PARTIAL}: started from {seeds[exp_name]}")
            setup = make_setup(exp)
            protocol["sources"] = setup.sources
            results = run_experiment(setup, out_dir, protocol)
        protocol["command"], protocol["commit"] = shlex.join(["python", *sys.argv]), commit
        if trains:
            written = write_identification(out_dir, results, protocol)
        else:
            written = write_outputs(out_dir, results, exp, protocol)
        for path in written:
            print(f"wrote {path}")
        run_dir = log_experiment(out_dir, exp_name, protocol, written, cfg.wandb_mode)
        if run_dir is not None:
            print(f"W&B ({cfg.wandb_mode}): {run_dir}")


if __name__ == "__main__":
    main()
