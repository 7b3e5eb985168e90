"""An experiment's trials: every (condition, model) pair on the same seeded trials, with a
progress line and a partial-results file that a rerun resumes from. Each condition runs in an
env batch of its own, except a sweep axis's points, which share one (:func:`condition_groups`)."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictSequential

from embodyrl.config_utils import dataclass_from_dict
from embodyrl.eval.change import summarize_split
from embodyrl.eval.convergence import convergence_times, summarize_convergence
from embodyrl.eval.descriptions import probe_policy
from embodyrl.eval.estimates import (
    AdaptiveProbe,
    estimate_metrics,
    load_adaptive_probe,
    summarize_estimates,
)
from embodyrl.eval.locomotion import evaluate_trials
from embodyrl.eval.metrics import FailureRule, summarize
from embodyrl.eval.paper.config import DESCRIPTION, NOT_TRAINED, ExperimentConfig
from embodyrl.eval.paper.probes import (
    FOOT_CONTACT,
    MASS_EST,
    MASS_TRUE,
    WIDTH_EST,
    WIDTH_TRUE,
    ChangeRecord,
    FootContact,
)
from embodyrl.eval.paper.resume import (
    TRIALS,
    model_fingerprints,
    saved_pairs,
    trial_config,
    weight_aliases,
)
from embodyrl.eval.rollout import base_go2
from embodyrl.eval.threads import torch_threads
from embodyrl.io import atomic_write
from embodyrl.modules.implicit import is_implicit
from embodyrl.modules.loading import load_policy
from embodyrl.provenance import git_commit
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.condition_env import (
    change_index,
    check_same_trial_clock,
    make_condition_env,
)
from embodyrl.tasks.conditions import Change, Condition, parse_condition, resolve_conditions
from embodyrl.zoo import resolve

PARTIAL = "partial.json"
SWEEP_TERMS = {
    "fr_leg": lambda v: {"joint_limit_scale": {"FR": v}},
    "all_legs": lambda v: {"joint_limit_scale": v},
    "trunk_mass": lambda v: {"trunk_mass_offset": v},
}


def sweep_point(axis: str, value: float) -> str:
    return f"{axis}_{value:g}"


def experiment_conditions(cfg: ExperimentConfig) -> list[Condition]:
    """The conditions of ``cfg``: sweep points, or its named / inline conditions (with
    ``change_at_s`` replacing their change time)."""
    if cfg.kind == "sweeps":
        return [
            parse_condition(
                {"name": sweep_point(axis, v), "command": cfg.command, **SWEEP_TERMS[axis](v)}
            )
            for axis, values in cfg.sweeps.items()
            for v in values
        ]
    conds = resolve_conditions(cfg.conditions)
    if cfg.change_at_s is not None:
        conds = [
            dataclasses.replace(c, change=Change(float(cfg.change_at_s), c.change.values))
            if c.change is not None
            else c
            for c in conds
        ]
    return conds


@dataclasses.dataclass
class Setup:
    """What every trial batch of an experiment shares."""

    cfg: ExperimentConfig
    policy: Any
    env_cfg: dict | None
    band: EvaluationBand | None
    adaptive: dict[str, AdaptiveProbe]
    sources: dict[str, str]
    implicit: Any = None
    """The implicit policy (``cfg.implicit``), or None: reported as not trained."""
    implicit_env_cfg: dict | None = None
    """Its own training env config (its history window included)."""

    def env_cfg_of(self, model: str) -> dict | None:
        """The env config ``model`` runs in: the implicit policy's own, else the base policy's."""
        return self.implicit_env_cfg if model == "implicit" else self.env_cfg

    def trained(self, model: str) -> bool:
        return model not in NOT_TRAINED or (model == "implicit" and self.implicit is not None)


def make_setup(cfg: ExperimentConfig) -> Setup:
    """Load the base policy and the adapters the models need (zoo names or files)."""
    policy_file = resolve(cfg.policy, kind="policy", key="experiment.policy")
    policy, state = load_policy(policy_file)
    env_cfg = state["config"].get("env")
    band = None if cfg.band is None else dataclass_from_dict(EvaluationBand, cfg.band, "band")
    adaptive, sources = {}, {"policy": str(policy_file)}
    for model in ("explicit", "latent"):
        if model in cfg.models:
            adapter_file = resolve(
                cfg.adapters[model], kind="adapter", key=f"experiment.adapters.{model}"
            )
            adaptive[model], _ = load_adaptive_probe(policy_file, adapter_file, env_cfg)
            sources[model] = str(adapter_file)
    setup = Setup(cfg, policy, env_cfg, band, adaptive, sources)
    if "implicit" in cfg.models and cfg.implicit is not None:
        implicit_file = resolve(cfg.implicit, kind="policy", key="experiment.implicit")
        setup.implicit, implicit_state = load_policy(implicit_file)
        if not is_implicit(setup.implicit):
            raise ValueError(
                f"experiment.implicit={cfg.implicit!r} is not an implicit policy (its run config "
                "has implicit: null): use a checkpoint of preset=implicit"
            )
        setup.implicit_env_cfg = implicit_state["config"].get("env")
        check_same_trial_clock(
            env_cfg, setup.implicit_env_cfg, f"experiment.implicit={cfg.implicit!r}"
        )
        sources["implicit"] = str(implicit_file)
    return setup


def _convergence(kept, cond: Condition, index: int, end: torch.Tensor, dt: float) -> dict:
    """Convergence of the changed quantity's estimate, and its mean trace against the truth."""
    changed = cond.change.values
    if "trunk_mass_offset" in changed:
        est, true = kept.get(MASS_EST)[..., 0], kept.get(MASS_TRUE)[..., 0]
        quantity = "trunk_mass"
    elif "joint_limit_scale" in changed and WIDTH_EST in kept.keys(include_nested=True):
        est, true = kept.get(WIDTH_EST)[..., 0], kept.get(WIDTH_TRUE)[..., 0]
        quantity = "fr_range_width"
    else:
        return {}
    times = convergence_times(est, true[:, index], true[:, index + 1], index, dt, end)
    return {
        "quantity": quantity,
        "dt": dt,
        **summarize_convergence(times),
        "estimate_mean": _episode_mean(est, end),
        "truth_mean": _episode_mean(true, end),
    }


def _episode_mean(x: torch.Tensor, end: torch.Tensor) -> list[float]:
    """Per step, the mean over the envs still in their first episode (``end`` [N]: the first
    step not in it; a fallen env's later steps are the reset episode's); NaN where none is."""
    alive = torch.arange(x.shape[1]) < end.unsqueeze(1)
    mean = (x * alive).sum(0) / alive.sum(0)  # 0 / 0: NaN, a gap in the plot
    return mean.tolist()


def run_pair(setup: Setup, cond: Condition, model: str) -> dict[str, Any]:
    """One (condition, model) result: the summary, its split at the change, and the
    experiment's per-step extras (convergence for changes, trial 0's foot contacts)."""
    return run_group(setup, [cond], model)[cond.name]


def run_group(setup: Setup, conds: list[Condition], model: str) -> dict[str, dict[str, Any]]:
    """``{condition: result}`` (as :func:`run_pair`) of ``model`` on ``conds`` (one command)
    in one env batch: env ``k * trials + i`` is trial ``i`` of condition ``k``, with the same
    nuisance draws as trial ``i`` of every other condition."""
    cfg, env_cfg = setup.cfg, setup.env_cfg_of(model)
    env = make_condition_env(conds, cfg.trials, cfg.seed, env_cfg, setup.band)
    index = change_index(conds[0], env_cfg)
    fed, keep = probe_policy_or_adaptive(setup, model, env)
    if cfg.kind == "gaits":
        env.append_transform(FootContact())
        keep = (*keep, FOOT_CONTACT)
    every = evaluate_trials(env, fed, cfg.num_steps, FailureRule(), keep=keep, split_at=index)
    dt = base_go2(env).dt
    env.close()
    n = cfg.trials
    return {c.name: _result(setup, c, model, every[k * n : (k + 1) * n], index, dt)
            for k, c in enumerate(conds)}  # fmt: skip


def _result(setup: Setup, cond: Condition, model: str, per_trial, index, dt) -> dict[str, Any]:
    out = summarize(per_trial, dt)
    # per-trial returns, in trial order: models compared pairwise on the same trials
    out["trial_returns"] = per_trial["return"].tolist()
    if index is not None:
        out.update(summarize_split(per_trial, index, dt))
    kept = per_trial.get("kept", None)
    if model in setup.adaptive:
        columns = setup.adaptive[model].columns
        out.update(summarize_estimates(estimate_metrics(kept, per_trial["fail_step"], columns)))
    if index is not None and kept is not None:
        end = (per_trial["fail_step"] + 1).clamp(max=kept.shape[1])
        conv = _convergence(kept, cond, index, end, dt)
        if conv:
            out["convergence"] = conv
    if setup.cfg.kind == "gaits":
        out["foot_contact_trial0"] = kept.get(FOOT_CONTACT)[0].tolist()
    return out


def probe_policy_or_adaptive(setup: Setup, model: str, env) -> tuple[Any, tuple]:
    """The policy module ``model`` runs on ``env`` and the per-step keys to keep."""
    if model in setup.adaptive:
        probe = setup.adaptive[model]
        env.append_transform(probe.window())
        record = ChangeRecord(probe.columns if probe.explicit else None)
        keep = probe.keys + (tuple(record.out_keys) if setup.cfg.kind == "abrupt" else ())
        return TensorDictSequential(probe.fed(), record), keep
    if model == "implicit":  # reads its history window, no description
        return setup.implicit, ()
    return probe_policy(setup.policy, DESCRIPTION[model], setup.env_cfg), ()


def run_experiment(
    setup: Setup,
    out_dir: str | Path,
    protocol: dict,
    progress: Callable[[str], None] = print,
) -> dict[str, dict[str, Any]]:
    """``{condition: {model: result}}`` for every pair, resuming from ``out_dir/partial.json``
    (written after each env batch; :func:`~embodyrl.eval.paper.resume.saved_pairs` says which
    saved pairs are kept); models not yet trained get ``{"status": "not trained"}``. Each
    result records the sha256 of its model's files and the commit it ran at."""
    cfg = setup.cfg
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / PARTIAL
    fingerprints = model_fingerprints(setup.sources, cfg.models)
    trials = trial_config(cfg)
    aliases = weight_aliases(setup.sources)
    results, others, rerun = saved_pairs(path, trials, fingerprints, aliases)
    if rerun:
        progress(f"{path}: {rerun} saved pairs run again (their model's files changed)")
    commit = git_commit()
    groups = condition_groups(cfg)
    work = [(g, m) for g in groups for m in cfg.models]
    n_pairs = sum(len(g) for g, _ in work)
    start, done_now, i = time.monotonic(), 0, 0
    with torch_threads():
        for j, (group, model) in enumerate(work):
            todo = [c for c in group if model not in results.get(c.name, {})]
            i += len(group)
            if not todo:
                continue
            if not setup.trained(model):
                new = {c.name: {"status": "not trained"} for c in todo}
            else:
                new = run_group(setup, todo, model)
                done_now += len(todo)
            for name, result in new.items():
                result.update(source_sha256=fingerprints[model], commit=commit)
                results.setdefault(name, {})[model] = result
            union = {c: {**others.get(c, {}), **results.get(c, {})} for c in {*others, *results}}
            body = {"protocol": protocol, TRIALS: trials, "results": union}
            atomic_write(path, json.dumps(body) + "\n")
            rate = (time.monotonic() - start) / max(done_now, 1)
            left = sum(1 for g, m in work[j + 1 :] for c in g if m not in results.get(c.name, {}))
            what = todo[0].name if len(todo) == 1 else f"{todo[0].name}..{todo[-1].name}"
            progress(_bar(i, n_pairs, f"{what} {model}", rate * left))
    return _in_config_order(results, groups, cfg.models)


def _in_config_order(
    results: dict[str, dict[str, Any]], groups: list[list[Condition]], models: list[str]
) -> dict[str, dict[str, Any]]:
    """``results`` with conditions and models in the experiment's order, however many of its
    pairs were kept from an earlier run (they come first in ``results``)."""
    names = [c.name for g in groups for c in g]
    return {n: {m: results[n][m] for m in models if m in results.get(n, {})} for n in names}


def condition_groups(cfg: ExperimentConfig) -> list[list[Condition]]:
    """The env batches of an experiment: a sweep axis's points together (one command, so
    one batch), every other condition alone."""
    conds = experiment_conditions(cfg)
    if cfg.kind != "sweeps":
        return [[c] for c in conds]
    names = {axis: {sweep_point(axis, v) for v in vs} for axis, vs in cfg.sweeps.items()}
    return [[c for c in conds if c.name in names[axis]] for axis in cfg.sweeps]


def _bar(i: int, n: int, what: str, eta_s: float, width: int = 24) -> str:
    filled = int(width * i / n)
    eta = "?" if math.isnan(eta_s) else f"{eta_s / 60:.1f} min"
    return f"[{'#' * filled}{'.' * (width - filled)}] {i}/{n} {what} (ETA {eta})"


__all__ = [
    "Setup",
    "experiment_conditions",
    "make_setup",
    "run_experiment",
    "condition_groups",
    "run_group",
    "run_pair",
    "sweep_point",
]
