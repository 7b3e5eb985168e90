"""How well the policy's own observations name a body without the description
(docs/evaluation.md, "Identifiability from the policy's observations").

python recipes/identifiability.py checkpoint=<policy.pt> out_dir=<dir>

Writes ``<out_dir>/identifiability.json`` and prints the table; each condition's row is saved
to ``<out_dir>/identifiability_partial.json`` as it is ready (removed once the final file is
written), so the same command with the ``out_dir=`` it prints continues an interrupted run (the
default out_dir is a new folder each run). The results page
(``recipes/render_results.py``) shows the one at ``artifacts/paper_eval/identifiability.json``.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.config_utils import to_plain
from embodyrl.eval.checks import check_output_dir
from embodyrl.eval.conditions import as_conditions
from embodyrl.eval.identifiability import identifiability
from embodyrl.io import atomic_write
from embodyrl.reports.identifiability import identifiability_lines
from embodyrl.training.pipeline import refuse_keys_the_recipe_lacks


@hydra.main(config_path="../configs", config_name="identifiability", version_base="1.3")
@exit_on_bad_input
def main(cfg: DictConfig) -> None:
    refuse_keys_the_recipe_lacks(to_plain(cfg), "identifiability")
    out_dir = Path(cfg.out_dir) if cfg.out_dir else Path(HydraConfig.get().runtime.output_dir)
    check_output_dir("out_dir", out_dir)
    bodies = OmegaConf.to_container(cfg.bodies, resolve=True)
    total = 2 * len(as_conditions([cfg.reference, *bodies])) - 1  # rollouts, then classifiers
    partial = out_dir / "identifiability_partial.json"
    print(f"rows are saved to {partial} as they come; if stopped, run the same command with "
          f"out_dir={out_dir}", flush=True)  # fmt: skip
    with tqdm(total=total, desc="identifiability", unit="stage") as bar:
        data = identifiability(
            cfg.checkpoint,
            bodies,
            reference=cfg.reference,
            description=cfg.description,
            windows=list(cfg.windows),
            feature_sets=list(cfg.feature_sets),
            trials=cfg.trials,
            steps=cfg.steps,
            skip=cfg.skip,
            stride=cfg.stride,
            seed=cfg.seed,
            tick=lambda stage: (bar.set_postfix_str(stage), bar.update()),
            partial=partial,
        )
    data["protocol"]["command"] = shlex.join(["python", *sys.argv])
    out_dir.mkdir(parents=True, exist_ok=True)
    path = atomic_write(out_dir / "identifiability.json", json.dumps(data, indent=2) + "\n")
    partial.unlink(missing_ok=True)  # the whole run is in the final file
    print("\n".join(identifiability_lines(data)))
    print(f"results: {path}")


if __name__ == "__main__":
    main()
