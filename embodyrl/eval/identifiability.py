"""How much of a body the policy's own observations name without the description.

A URMA policy is memoryless: if one step of its joint state already tells a locked leg from an
intact one, No Adaptation (the canonical description) can react to the lock as well as the
Oracle, and the description is redundant there. This module measures that. It rolls a policy
(fed a chosen description, e.g. the canonical one) on a reference body and on each condition,
with the same seed and the evaluation band, then trains a small classifier per condition to
tell the condition's windows of observation from the reference's:

- a condition that only restricts one leg is probed on that leg's three joints only (which leg is
  restricted is what the description names); any other body on every joint and the trunk
  signals (angular velocity, projected gravity; not the command);
- each feature set is a choice of joint-state columns (:data:`FEATURE_SETS`) and each window a
  number of consecutive steps, flattened;
- trials are split into training and held-out trials (never steps of one trial on both sides),
  and the accuracy is the mean over held-out trials of each trial's accuracy, with a 95 %
  interval over those trials. 0.5 is chance (both classes are equally many).

Every body rolls out from the same seed as the reference, so its trials start alike and see the
same noise: where the body never changes the physics (a restricted range the gait never
reaches), its trajectories equal the reference's bit for bit. Each row therefore also reports
how far the body's joint positions ever get from the reference's (``max_joint_pos_change``,
radians, the truth, not the noisy observation) and in how many trials they differ at all, and
how many trials ended their episode within the rollout (a fall, or a physics blow-up that reset
the env: the collector goes on with a new episode, so such trials mix two episodes).

Each condition is classified as soon as it is rolled out; ``on_row`` hands each row over as it
is ready (the recipe saves them), and ``done`` rows are not measured again (a rerun continues).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from torch import nn

from embodyrl import keys
from embodyrl.embodiment.terms import JOINTS_PER_LEG, LEG_NAMES
from embodyrl.eval.conditions import DEFAULT_BAND, as_conditions
from embodyrl.eval.descriptions import description_name, probe_policy
from embodyrl.eval.metrics import mean_interval
from embodyrl.eval.partial import saved_under
from embodyrl.eval.rollout import PROBE, run_trials
from embodyrl.io import atomic_write, file_md5
from embodyrl.keys import BLOWUP, NEXT, TERMINATED
from embodyrl.modules.loading import load_policy
from embodyrl.provenance import git_commit
from embodyrl.tasks.condition_env import make_condition_env
from embodyrl.tasks.conditions import Condition

#: Feature set name -> joint-state columns (docs/interfaces.md: position, velocity, previous
#: action).
FEATURE_SETS: dict[str, tuple[int, ...]] = {
    "q, qdot, prev action": (0, 1, 2),
    "q, qdot": (0, 1),
    "prev action": (2,),
}
#: ``"body_state"`` columns of the whole-body probe: angular velocity (0-2), gravity (6-8).
TRUNK_COLUMNS = (0, 1, 2, 6, 7, 8)
#: The true joint positions the rollout keeps (the probe's truth after each step).
JOINT_POS = (keys.NEXT, PROBE, "joint_pos")


def cell_name(feature_set: str, window: int) -> str:
    """A result cell's name: the feature set and the window length."""
    return f"{feature_set} / T={window}"


def restricted_leg(condition: Condition) -> str | None:
    """The one leg whose range ``condition`` scales below 1 when that is all it changes, else
    None (a payload, several legs, a leg and a payload)."""
    scales = condition.embodiment.get("joint_limit_scale")
    if not isinstance(scales, Mapping) or set(condition.embodiment) != {"joint_limit_scale"}:
        return None
    legs = [leg for leg, s in scales.items() if float(s) < 1.0]
    return legs[0] if len(legs) == 1 else None


def window_features(
    joint_state: torch.Tensor,
    body_state: torch.Tensor,
    leg: str | None,
    columns: Sequence[int],
    window: int,
    stride: int,
) -> torch.Tensor:
    """``[N, S, J, 3]`` joint state and ``[N, S, 9]`` body state -> ``[N, W, window * F]``:
    windows of ``window`` consecutive steps ending every ``stride`` steps, of one leg's joints
    (``leg``) or of every joint plus the trunk signals (``leg=None``)."""
    steps = joint_state.shape[1]
    if window < 1 or stride < 1:
        raise ValueError(f"window and stride must be >= 1, got {window} and {stride}")
    if window > steps:
        raise ValueError(f"window={window} exceeds the {steps} steps rolled out")
    cols = list(columns)
    if leg is None:
        per_step = torch.cat(
            [joint_state[..., cols].flatten(-2), body_state[..., list(TRUNK_COLUMNS)]], dim=-1
        )
    else:
        if leg not in LEG_NAMES:
            raise ValueError(f"leg={leg!r}: use one of {LEG_NAMES}")
        first = LEG_NAMES.index(leg) * JOINTS_PER_LEG
        per_step = joint_state[:, :, first : first + JOINTS_PER_LEG][..., cols].flatten(-2)
    ends = torch.arange(window - 1, steps, stride)
    offsets = torch.arange(-window + 1, 1)
    return per_step[:, ends[:, None] + offsets].flatten(-2)  # [N, W, window, F] -> [N, W, window*F]


#: Of each side's trials, the share that trains the probe (the rest are held out).
TRAIN_FRACTION = 0.75


def probe_accuracy(
    positive: torch.Tensor,
    negative: torch.Tensor,
    *,
    train_fraction: float = TRAIN_FRACTION,
    iterations: int = 600,
    seed: int = 0,
) -> dict[str, float]:
    """Held-out accuracy of an MLP telling ``positive`` [N, W, F] windows from ``negative``
    [N, W, F] ones, split by trial (the first ``train_fraction`` of each side's trials train):
    the mean over held-out trials of each trial's accuracy, with its 95 % interval."""
    if positive.shape[1:] != negative.shape[1:]:
        raise ValueError(
            f"positive {tuple(positive.shape)} and negative {tuple(negative.shape)} windows differ"
        )
    n_train = int(min(len(positive), len(negative)) * train_fraction)
    if n_train < 1 or n_train >= min(len(positive), len(negative)):
        raise ValueError(
            f"train_fraction={train_fraction} leaves no training or no held-out trial of "
            f"{min(len(positive), len(negative))}"
        )
    g = torch.Generator().manual_seed(seed)
    x = torch.cat([positive[:n_train], negative[:n_train]]).flatten(0, 1)
    y = torch.cat(
        [torch.ones(n_train * positive.shape[1]), torch.zeros(n_train * negative.shape[1])]
    )
    mean, std = x.mean(0), x.std(0) + 1e-6
    with torch.random.fork_rng():  # seeded weights without touching the caller's RNG
        torch.manual_seed(seed)
        net = nn.Sequential(
            nn.Linear(x.shape[-1], 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(), nn.Linear(64, 1)
        )
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(iterations):
        idx = torch.randint(len(x), (min(1024, len(x)),), generator=g)
        logits = net((x[idx] - mean) / std).squeeze(-1)
        loss = nn.functional.binary_cross_entropy_with_logits(logits, y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        right_pos = net((positive[n_train:] - mean) / std).squeeze(-1) > 0
        right_neg = net((negative[n_train:] - mean) / std).squeeze(-1) <= 0
    per_trial = torch.cat([right_pos.float().mean(-1), right_neg.float().mean(-1)])
    value, low, high = mean_interval(per_trial)
    return {"accuracy": value, "ci_low": low, "ci_high": high, "held_out_trials": len(per_trial)}


def rollout_observations(
    policy: TensorDictModuleBase,
    condition: Condition,
    *,
    trials: int,
    steps: int,
    skip: int,
    seed: int,
    env_cfg: Mapping[str, Any] | None,
    description: str,
) -> TensorDict:
    """[trials]: ``"steps"``, the policy's ``joint_state`` [trials, steps - skip, J, 3] and
    ``body_state``, and the true joint positions (``JOINT_POS``), on ``condition`` after the
    first ``skip`` steps (the landing); ``"ended"`` and ``"blew_up"``, whether a trial's episode
    ended (fell or blew up) or blew up within the rollout. The env is built from ``seed``, so
    every condition sees the same starts, nuisance draws and noise."""
    env = make_condition_env(condition, trials, seed, env_cfg, DEFAULT_BAND)
    try:
        fed = probe_policy(policy, description, env_cfg)
        rolled = run_trials(env, fed, steps, keep=(keys.JOINT_STATE, keys.BODY_STATE))
    finally:
        env.close()
    every = rolled["steps"]
    blew_up = every[NEXT, BLOWUP].reshape(trials, -1).any(-1)
    ended = every[NEXT, TERMINATED].reshape(trials, -1).any(-1) | blew_up
    kept = every[:, skip:].select(keys.JOINT_STATE, keys.BODY_STATE, JOINT_POS)
    return TensorDict({"steps": kept, "ended": ended, "blew_up": blew_up}, batch_size=[trials])


def physics_change(body: torch.Tensor, reference: torch.Tensor) -> dict[str, float]:
    """How far ``body``'s true joint positions [N, S, J] get from ``reference``'s on the same
    trials: the largest change (rad) and the share of trials where they differ at all."""
    per_trial = (body - reference).abs().flatten(1).amax(-1)
    return {
        "max_joint_pos_change": per_trial.max().item(),
        "trials_changed": (per_trial > 0).float().mean().item(),
    }


def condition_row(
    cond: Condition,
    observed: TensorDict,
    reference: TensorDict,
    windows: Sequence[int],
    feature_sets: Sequence[str],
    stride: int,
    seed: int,
) -> dict[str, Any]:
    """One condition's row: the probed leg, the physics change, the trials whose episode
    ended, and a classifier's held-out accuracy per window and feature set."""
    leg = restricted_leg(cond)
    cells = {}
    for window in windows:
        for fset in feature_sets:
            pos, neg = (
                window_features(
                    side["steps"][keys.JOINT_STATE],
                    side["steps"][keys.BODY_STATE],
                    leg,
                    FEATURE_SETS[fset],
                    window,
                    stride,
                )
                for side in (observed, reference)
            )
            cells[cell_name(fset, window)] = probe_accuracy(pos, neg, seed=seed)
    change = physics_change(observed["steps"][JOINT_POS], reference["steps"][JOINT_POS])
    ends = {
        "episodes_ended": int(observed["ended"].sum()),
        "blowups": int(observed["blew_up"].sum()),
        "reference_episodes_ended": int(reference["ended"].sum()),
    }
    return {"probed": leg or "whole body", **change, **ends, "cells": cells}


def identifiability_protocol(
    checkpoint, description, reference, trials, steps, skip, stride, seed, windows, feature_sets
) -> dict[str, Any]:
    """What the rows depend on (the checkpoint by md5, the settings, the commit)."""
    return {
        "checkpoint": str(checkpoint),
        "checkpoint_md5": file_md5(Path(checkpoint)),
        "description": description_name(description),
        "reference": reference,
        "trials": trials,
        "steps": steps,
        "skip": skip,
        "stride": stride,
        "seed": seed,
        "windows": list(windows),
        "feature_sets": list(feature_sets),
        "commit": git_commit(),
    }


def identifiability(
    checkpoint: str | Path,
    conditions: Sequence[Any],
    *,
    reference: Any = "nominal_forward",
    description: Any = "nominal",
    windows: Sequence[int] = (1, 5, 20),
    feature_sets: Sequence[str] = tuple(FEATURE_SETS),
    trials: int = 48,
    steps: int = 300,
    skip: int = 50,
    stride: int = 5,
    seed: int = 999,
    tick: Callable[[str], None] | None = None,
    partial: str | Path | None = None,
) -> dict[str, Any]:
    """Per condition, window and feature set, how well a classifier tells the condition from
    ``reference`` by the observations of ``checkpoint``'s policy fed ``description``
    (module docstring); the protocol (checkpoint md5, seeds, counts, commit) is included.
    ``tick(stage)`` is called after each rollout and after each condition's classifiers (a
    progress bar of ``2 * len(conditions) + 1`` stages). ``partial``: a JSON file that gets
    each row as it is ready; the rows it holds from a run of the same protocol are kept and not
    measured again (another protocol is refused, naming the setting)."""
    path = Path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint={str(checkpoint)!r}: no such file")
    unknown = [f for f in feature_sets if f not in FEATURE_SETS]
    if unknown:
        raise ValueError(f"feature_sets {unknown}: use some of {list(FEATURE_SETS)}")
    if not 0 <= skip < steps:
        raise ValueError(f"skip={skip} must be in [0, steps={steps})")
    bad = [w for w in windows if isinstance(w, bool) or not isinstance(w, int)
           or not 1 <= w <= steps - skip]  # fmt: skip
    if bad or not windows:
        raise ValueError(
            f"windows={list(windows)}: each an integer in [1, steps - skip = {steps - skip}]"
        )
    if isinstance(stride, bool) or not isinstance(stride, int) or stride < 1:
        raise ValueError(f"stride={stride!r} must be an integer >= 1")
    n_train = int(trials * TRAIN_FRACTION) if isinstance(trials, int) else 0
    if not 1 <= n_train < trials:
        raise ValueError(f"trials={trials!r}: at least 2, so 3/4 train and 1 trial is held out")
    ref, *conds = as_conditions([reference, *conditions])
    if not conds:
        raise ValueError("conditions=[]: give at least one condition to tell from the reference")
    if any(c.batch_key != ref.batch_key for c in conds):
        raise ValueError(f"every condition needs the reference's command ({ref.name})")
    protocol = identifiability_protocol(
        checkpoint, description, ref.name, trials, steps, skip, stride, seed, windows, feature_sets
    )
    remedy = "another out_dir, or delete it to start again"
    done = {} if partial is None else saved_under(partial, protocol, "rows", remedy) or {}
    policy, state = load_policy(path)

    def rollout(cond: Condition) -> TensorDict:
        observed = rollout_observations(
            policy, cond, trials=trials, steps=steps, skip=skip, seed=seed,
            env_cfg=state["config"].get("env"), description=protocol["description"],
        )  # fmt: skip
        if tick is not None:
            tick(f"rollout {cond.name}")
        return observed

    reference_obs, rows = rollout(ref), {}
    for cond in conds:
        if cond.name in done:
            rows[cond.name] = done[cond.name]
            if tick is not None:
                tick(f"rollout {cond.name} (kept)")
                tick(f"classify {cond.name} (kept)")
            continue
        observed = rollout(cond)
        rows[cond.name] = condition_row(
            cond, observed, reference_obs, windows, feature_sets, stride, seed
        )
        if partial is not None:
            atomic_write(partial, json.dumps({"protocol": protocol, "rows": rows}, indent=2))
        if tick is not None:
            tick(f"classify {cond.name}")
    return {"protocol": protocol, "rows": rows}


__all__ = [
    "FEATURE_SETS",
    "JOINT_POS",
    "TRUNK_COLUMNS",
    "cell_name",
    "condition_row",
    "identifiability",
    "identifiability_protocol",
    "physics_change",
    "probe_accuracy",
    "restricted_leg",
    "rollout_observations",
    "window_features",
]
