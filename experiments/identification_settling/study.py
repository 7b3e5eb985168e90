"""Why the explicit adapter's estimates do not settle after an abrupt change (README.md).

Rolls the shipped adaptive policy (base policy + explicit adapter) through the paper's abrupt
changes and records, per env and step, every FR joint's estimated and true range and the
trunk-mass estimate. Reports, after the change: bias and within-env noise per quantity and FR
joint, the share of steps inside the 20 % band, and the convergence time of the raw estimate
and of causal exponential filters of it (is the miss noise, which a filter removes, or bias,
which it cannot?).

    python experiments/identification_settling/study.py [trials=32] [acting=adaptive|oracle]
        [conditions=abrupt] [out=runs/studies/identification_settling/<acting>]
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential

from embodyrl.envs.description import MASS_SCALE, column_indices
from embodyrl.eval.convergence import convergence_times, summarize_convergence
from embodyrl.eval.descriptions import probe_policy
from embodyrl.eval.locomotion import evaluate_trials
from embodyrl.eval.metrics import FailureRule
from embodyrl.eval.paper.config import DESCRIPTION, ExperimentConfig
from embodyrl.eval.paper.probes import FR_JOINTS
from embodyrl.eval.paper.run import experiment_conditions, make_setup
from embodyrl.eval.rollout import base_go2
from embodyrl.eval.threads import torch_threads
from embodyrl.keys import (
    BODY_DESCRIPTION,
    EST_BODY_DESCRIPTION,
    EST_JOINT_PARAMS,
    JOINT_DESCRIPTION,
)
from embodyrl.modules.adapters import load_adapter
from embodyrl.tasks.condition_env import change_index, make_condition_env

REC = "study_id"
KEYS = {q: (REC, q) for q in ("lo_est", "hi_est", "lo_true", "hi_true", "mass_est", "mass_true")}
JOINTS = ("hip", "thigh", "calf")
FILTER_TAUS_S = (0.0, 0.1, 0.2, 0.4, 1.0)


class RangeRecord(TensorDictModuleBase):
    """The FR joints' estimated and true range [N, 3] and the trunk mass (kg offset) [N, 1]."""

    in_keys = [BODY_DESCRIPTION, EST_BODY_DESCRIPTION, JOINT_DESCRIPTION, EST_JOINT_PARAMS]
    out_keys = list(KEYS.values())

    def __init__(self, columns: tuple[str, ...]) -> None:
        super().__init__()
        self.est_idx = [list(columns).index(c) for c in ("range_min", "range_max")]
        self.true_idx = column_indices(("range_min", "range_max"))

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        est = td.get(EST_JOINT_PARAMS)[..., FR_JOINTS, :]
        true = td.get(JOINT_DESCRIPTION)[..., FR_JOINTS, :]
        td.set(KEYS["lo_est"], est[..., self.est_idx[0]].float())
        td.set(KEYS["hi_est"], est[..., self.est_idx[1]].float())
        td.set(KEYS["lo_true"], true[..., self.true_idx[0]].float())
        td.set(KEYS["hi_true"], true[..., self.true_idx[1]].float())
        td.set(KEYS["mass_est"], (td.get(EST_BODY_DESCRIPTION)[..., :1] * MASS_SCALE).float())
        td.set(KEYS["mass_true"], (td.get(BODY_DESCRIPTION)[..., :1] * MASS_SCALE).float())
        return td


def ema(x: torch.Tensor, tau_s: float, dt: float) -> torch.Tensor:
    """Causal exponential filter along dim 1 with time constant ``tau_s`` (0: unfiltered)."""
    if tau_s <= 0:
        return x
    a = 1.0 - math.exp(-dt / tau_s)
    out = x.clone()
    for t in range(1, x.shape[1]):
        out[:, t] = out[:, t - 1] + a * (x[:, t] - out[:, t - 1])
    return out


def describe(est, true, index, end, dt) -> dict:
    """Bias, noise, in-band share after the change (steps from 2 s after it), settling."""
    before, after = true[:, index - 1], true[:, -1]
    band = 0.2 * (after - before).abs()
    late = slice(index + int(2.0 / dt), None)
    err = est[:, late] - after.unsqueeze(1)
    out = {
        "truth_before": before.mean().item(),
        "truth_after": after.mean().item(),
        "band": band.mean().item(),
        "bias_late": err.mean().item(),
        "noise_within_env_late": est[:, late].std(1).mean().item(),
        "in_band_share_late": (err.abs() <= band.unsqueeze(1)).float().mean().item(),
    }
    for tau in FILTER_TAUS_S:
        times = convergence_times(ema(est, tau, dt), before, after, index, dt, end)
        out[f"settle_tau_{tau:g}s"] = summarize_convergence(times)
    return out


def acting_policy(setup, probe, acting: str) -> TensorDictModuleBase:
    """The adaptive policy (acts on its estimate), or the adapter run beside the Oracle (acts
    on the truth in the adapter's columns): the same estimates on the Oracle's states."""
    record = RangeRecord(probe.columns)
    if acting == "adaptive":
        return TensorDictSequential(probe.policy, record)
    adapter, _ = load_adapter(setup.sources["explicit"])
    oracle = probe_policy(setup.policy, DESCRIPTION["oracle"], setup.env_cfg)
    return TensorDictSequential(adapter, oracle, record)


def run(trials: int, out: Path, acting: str, conditions: list[str]) -> dict:
    cfg = ExperimentConfig(kind="abrupt", models=["explicit"], trials=trials, conditions=conditions)
    setup = make_setup(cfg)
    probe = setup.adaptive["explicit"]
    results = {}
    with torch_threads():
        for cond in experiment_conditions(cfg):
            env = make_condition_env(cond, trials, cfg.seed, setup.env_cfg, setup.band)
            env.append_transform(probe.window())
            fed = acting_policy(setup, probe, acting)
            index = change_index(cond, setup.env_cfg)
            per = evaluate_trials(env, fed, None, FailureRule(), keep=list(KEYS.values()))
            dt = base_go2(env).dt
            env.close()
            kept = per["kept"]
            end = (per["fail_step"] + 1).clamp(max=kept.shape[1])
            row = {"survival": (per["fail_step"] >= kept.shape[1]).float().mean().item()}
            get = {q: kept.get(k) for q, k in KEYS.items()}
            row["trunk_mass"] = describe(
                get["mass_est"][..., 0], get["mass_true"][..., 0], index, end, dt
            )
            for j, name in enumerate(JOINTS):
                for side in ("lo", "hi"):
                    row[f"fr_{name}_{side}"] = describe(
                        get[f"{side}_est"][..., j], get[f"{side}_true"][..., j], index, end, dt
                    )
                width_est = get["hi_est"][..., j] - get["lo_est"][..., j]
                width_true = get["hi_true"][..., j] - get["lo_true"][..., j]
                row[f"fr_{name}_width"] = describe(width_est, width_true, index, end, dt)
            w_est = (get["hi_est"] - get["lo_est"]).mean(-1)
            w_true = (get["hi_true"] - get["lo_true"]).mean(-1)
            row["fr_mean_width"] = describe(w_est, w_true, index, end, dt)
            results[cond.name] = row
            print(cond.name, json.dumps(row["fr_mean_width"]["settle_tau_0s"]), flush=True)
    out.mkdir(parents=True, exist_ok=True)
    results = {"acting": acting, "trials": trials, "results": results}
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {out / 'results.json'}")
    return results


if __name__ == "__main__":
    args = dict(a.split("=", 1) for a in sys.argv[1:])
    unknown = set(args) - {"trials", "out", "acting", "conditions"}
    if unknown:
        raise SystemExit(
            f"unknown arguments {sorted(unknown)}; allowed: trials=N out=DIR "
            "acting=adaptive|oracle conditions=a,b"
        )
    acting = args.get("acting", "adaptive")
    if acting not in ("adaptive", "oracle"):
        raise SystemExit(f"acting={acting!r}; allowed: adaptive, oracle")
    run(
        int(args.get("trials", 32)),
        Path(args.get("out", f"runs/studies/identification_settling/{acting}")),
        acting,
        args.get("conditions", "abrupt").split(","),
    )
