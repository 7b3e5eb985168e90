"""Evaluate a trained URMA checkpoint on conditions, with description probes (docs/evaluation.md).

python recipes/evaluate_locomotion.py checkpoint=base_policy     # a shipped model, on its card
python recipes/evaluate_locomotion.py checkpoint=<run>/checkpoints/latest.pt
python recipes/evaluate_locomotion.py checkpoint=... export_dir=artifacts/nominal_policy
python recipes/evaluate_locomotion.py checkpoint=... videos=[fr_leg_0.3]   # + a GIF each
python recipes/evaluate_locomotion.py checkpoint=... descriptions=[true,nominal,fr_leg_0.3] \
    'eval_conditions=[{name: rl_locked, joint_limit_scale: {RL: 0.0}, command: {vx: 0.4}}]'
python recipes/evaluate_locomotion.py checkpoint=<policy> adapter=<adapter>/best.pt \
    eval_conditions=[hardware]       # + the adaptive policy's row and its estimate errors
python recipes/evaluate_locomotion.py checkpoint=<implicit policy> \
    eval_conditions=[implicit_policy] criteria=implicit_policy   # one row: it reads no description
python recipes/evaluate_locomotion.py checkpoint=<policy> adapter=<adapter>/best.pt \
    descriptions=[]                  # the adaptive row only (Oracle/No Adaptation measured
                                     # before on the same seed and trials; see
                                     # recipes/adaptation_report.py)

Every result is written to ``<run dir>/eval_partial.json`` as soon as it is ready, so an
interrupted run keeps what it measured: the same command with ``resume=<run dir>`` measures
only the rest (:mod:`embodyrl.eval.partial`; the results equal an uninterrupted run's).
Conditions, videos, criteria and ``export_dir`` are checked before the first env step
(:mod:`embodyrl.eval.checks`).
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.eval.checks import (
    check_condition_envs,
    check_criteria_spec,
    check_output_dir,
    named_conditions,
)
from embodyrl.eval.conditions import (
    check_criteria,
    evaluate_conditions,
    record_condition_videos,
)
from embodyrl.eval.descriptions import (
    ADAPTIVE,
    IMPLICIT,
    LABELS,
    TRUE,
    description_name,
    policy_descriptions,
)
from embodyrl.eval.estimates import load_adaptive_probe
from embodyrl.eval.metrics import FailureRule
from embodyrl.eval.partial import PARTIAL, saved_results
from embodyrl.eval.shipped import card_defaults, given_keys
from embodyrl.inference import checkpoint_digests
from embodyrl.io import file_md5, file_sha256
from embodyrl.modules.loading import load_policy
from embodyrl.provenance import check_lineage_parent, git_commit
from embodyrl.reports.model_card import export_run, write_evaluation
from embodyrl.reports.tables import (
    comparison_table,
    criteria_lines,
    estimate_table,
    survival_cell,
)
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.criteria import named_criteria
from embodyrl.training.config import check_int
from embodyrl.training.pipeline import refuse_keys_the_recipe_lacks


def _headline(condition: str, description: str, s: dict) -> str:
    line = (
        f"{condition:>16} {LABELS.get(description, description):>13}: survival "
        f"{survival_cell(s)}, fell {s['fell']:.2f}, overspeed {s['overspeed']:.2f}, distance "
        f"{s['distance_m']:.2f}/{s['commanded_distance_m']:.1f} m, return {s['return']:.1f}"
    )
    if "trunk_mass_abs_error_kg" in s:
        line += f", trunk mass abs. error {s['trunk_mass_abs_error_kg']:.2f} kg"
    if "estimate_rmse" in s:
        line += f", joint estimate RMSE {s['estimate_rmse']:.4f}"
    return line


@hydra.main(config_path="../configs", config_name="evaluate_locomotion", version_base="1.3")
@exit_on_bad_input
def main(cfg: DictConfig) -> None:
    # checkpoint=base_policy: the shipped file, with its card's conditions and criteria
    refuse_keys_the_recipe_lacks(to_plain(cfg), "evaluate_locomotion")
    overrides = HydraConfig.get().overrides.task
    cfg = OmegaConf.create(card_defaults(to_plain(cfg), overrides))
    policy, state = load_policy(cfg.checkpoint)
    env_cfg = state["config"].get("env")
    band = None if cfg.band is None else dataclass_from_dict(EvaluationBand, cfg.band, "band")
    rule = dataclass_from_dict(FailureRule, cfg.failure, "failure")
    conditions = named_conditions("eval_conditions", cfg.eval_conditions)
    if not conditions:
        raise ValueError("eval_conditions=[] is not allowed: name at least one condition or set")
    for key, minimum, optional in (("trials", 1, False), ("seed", 0, False),
                                   ("num_steps", 1, True), ("video_steps", 1, False)):  # fmt: skip
        check_int(key, cfg[key], minimum, optional)
    video_conditions = named_conditions("videos", cfg.videos)
    check_condition_envs("eval_conditions", conditions, env_cfg, band)
    check_condition_envs("videos", video_conditions, env_cfg, band)
    criteria = named_criteria(to_plain(cfg.criteria))  # criteria=<set>: that set's criteria
    check_criteria_spec(criteria)
    check_output_dir("export_dir", cfg.export_dir)
    check_lineage_parent(cfg.lineage_parent)
    descriptions = policy_descriptions(  # an implicit policy: its one row
        policy,
        [description_name(d) for d in to_plain(cfg.descriptions)],
        "descriptions" in given_keys(overrides),
    )
    adaptive = None
    if cfg.adapter and IMPLICIT in descriptions:
        raise ValueError(f"adapter={cfg.adapter!r}: an implicit policy takes no adapter")
    if cfg.adapter:
        adaptive, states = load_adaptive_probe(
            cfg.checkpoint, cfg.adapter, env_cfg, body=cfg.adapter_body
        )
        descriptions += [] if ADAPTIVE in descriptions else [ADAPTIVE]
    run_dir = Path(cfg.resume or HydraConfig.get().runtime.output_dir)
    out_dir = Path(cfg.export_dir) if cfg.export_dir else run_dir
    protocol = {
        "command": shlex.join(["python", *sys.argv]),
        "commit": git_commit(),
        "checkpoint": str(cfg.checkpoint),
        "checkpoint_md5": file_md5(cfg.checkpoint),
        # every md5 naming these weights (the file's, and its training checkpoint's)
        "policy_md5s": sorted(checkpoint_digests(cfg.checkpoint, file_md5)),
        "checkpoint_sha256": file_sha256(cfg.checkpoint),
        "trials": cfg.trials,
        "num_steps": cfg.num_steps,
        "seed": cfg.seed,
        "descriptions": descriptions,
        "band": None if band is None else dataclasses.asdict(band),
        "failure": dataclasses.asdict(rule),
        "conditions": {c.name: c.as_config() for c in conditions},
    }
    if adaptive is not None:
        protocol["adapter"] = {
            "checkpoint": str(cfg.adapter),
            "checkpoint_md5": file_md5(cfg.adapter),
            "checkpoint_sha256": file_sha256(cfg.adapter),
            "config": states["adapter"]["adapter_config"],
            "features": states["adapter"].get("features"),
            "body": cfg.adapter_body,
        }
    done = saved_results(run_dir, protocol) if cfg.resume else {}
    partial: dict = {c: dict(by_description) for c, by_description in done.items()}
    kept = sum(map(len, done.values()))
    print(f"partial results: {run_dir / PARTIAL}" + (f" ({kept} kept)" if cfg.resume else "")
          + f"; if stopped, run the same command with resume={run_dir}", flush=True)  # fmt: skip

    def save_partial(condition: str, description: str, summary: dict) -> None:
        print(_headline(condition, description, summary), flush=True)
        partial.setdefault(condition, {})[description] = summary
        write_evaluation(run_dir, partial, {}, protocol=protocol, filename=PARTIAL)

    results = evaluate_conditions(
        policy,
        conditions,
        trials=cfg.trials,
        seed=cfg.seed,
        env_cfg=env_cfg,
        num_steps=cfg.num_steps,
        descriptions=descriptions,
        band=band,
        rule=rule,
        on_result=save_partial,
        adaptive=adaptive,
        done=done,
    )
    protocol["episode_s"] = next(iter(next(iter(results.values())).values()))["episode_s"]
    verdicts = check_criteria(results, criteria, IMPLICIT if IMPLICIT in descriptions else TRUE)
    print("\n".join(comparison_table(results)))
    print("\n".join(estimate_table(results)))
    print("\n".join(criteria_lines(verdicts)))
    try:
        videos = record_condition_videos(
            policy,
            video_conditions,
            out_dir,
            num_steps=cfg.video_steps,
            seed=cfg.seed,
            env_cfg=env_cfg,
            band=band,
        )
    except RuntimeError as e:  # no OpenGL here: keep the numbers, say why there is no video
        print(f"no videos: {e}")
        videos = []
    for path in videos:
        print(f"video: {path}")
    if cfg.export_dir:
        card = export_run(
            cfg.checkpoint,
            out_dir,
            results,
            verdicts,
            notes=cfg.notes,
            videos=videos,
            protocol=protocol,
            lineage_parent=cfg.lineage_parent,
        )
        print(f"model card: {card}")
    else:
        path = write_evaluation(out_dir, results, verdicts, videos=videos, protocol=protocol)
        print(f"results: {path}")
    print(json.dumps({"criteria": verdicts}, indent=2))


if __name__ == "__main__":
    main()
