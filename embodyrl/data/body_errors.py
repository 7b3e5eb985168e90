"""An explicit adapter's errors on a dataset split, body by body of its grid.

A collected dataset's rows carry their body: the joint-limit scale of each leg and the trunk-mass
offset (``joint_limit_scale``, ``trunk_mass_offset``). :func:`body_errors` runs the adapter on
windows of a split and reports, per value of the restricted leg's scale and per mass offset:

- ``width``: the restricted leg's joint-range width (range_max - range_min, the mean over its
  three joints, description units), estimate minus truth; on intact bodies every leg's;
- ``mass``: the trunk-mass estimate minus truth, in kg;

each as ``bias`` (mean error), ``rmse`` and ``noise`` (the standard deviation of the error over a
trajectory's steps, averaged over trajectories: what a filter could remove, unlike the bias).
It also pools the bodies into ``reaching`` (the restricted leg's scale at or below
``reaching_scale``: the restriction changes the motion), ``unreached`` (a restriction the gait
never reaches: scale above ``reaching_scale`` but below 1) and ``intact``.
"""

from __future__ import annotations

from collections import defaultdict

import torch

from embodyrl.data.dataset import (
    BODY_TARGET,
    JOINT_LIMIT_SCALE,
    JOINT_PARAMS,
    TRAJ,
    TRUNK_MASS_OFFSET,
    EmbodimentDataset,
)
from embodyrl.embodiment.terms import JOINTS_PER_LEG
from embodyrl.envs.description import MASS_SCALE
from embodyrl.keys import HISTORY, HISTORY_MASK
from embodyrl.modules.adapters import Adapter, load_adapter

CLASSES = ("reaching", "unreached", "intact")
#: The largest joint-limit scale whose restriction reaches the base policy's gait: in the
#: identifiability probe (``artifacts/paper_eval/identifiability.json``, the canonical
#: description acting) 20-step windows of the FR leg tell FR 0.1 from the intact robot at 0.93
#: and a lock at 1.00, but FR 0.15 and 0.2 at chance (0.49-0.50: their limits are touched in
#: some trials, too rarely for a signature) and FR 0.3-0.5 not at all (bit-identical).
REACHING_SCALE = 0.1


def _leg_widths(params: torch.Tensor, columns: tuple[str, ...]) -> torch.Tensor:
    """Per-leg mean joint-range width [B, 4] of per-joint params [B, J, P]."""
    lo, hi = columns.index("range_min"), columns.index("range_max")
    width = params[..., hi] - params[..., lo]
    return width.reshape(width.shape[0], -1, JOINTS_PER_LEG).mean(-1)


def _summary(err: torch.Tensor, traj: torch.Tensor) -> dict[str, float]:
    """bias, rmse, noise (mean within-trajectory std) and the window count of errors [N]."""
    noise = [err[traj == t].std().item() for t in traj.unique() if (traj == t).sum() > 1]
    return {
        "bias": err.mean().item(),
        "rmse": err.pow(2).mean().sqrt().item(),
        "noise": sum(noise) / len(noise) if noise else float("nan"),
        "windows": int(err.numel()),
    }


@torch.no_grad()
def body_errors(
    adapter: Adapter,
    dataset: EmbodimentDataset,
    reaching_scale: float = REACHING_SCALE,
    stride: int = 5,
    batch: int = 2048,
) -> dict:
    """The adapter's width and mass errors on ``dataset`` (every ``stride``-th row), by the
    restricted leg's scale, by mass offset and by class (see the module docstring). The
    dataset is left serving the adapter's ``columns`` (``select_columns``)."""
    if adapter.cfg.representation != "explicit":
        raise ValueError("body_errors needs an explicit adapter (it compares range estimates)")
    if not 0.0 <= reaching_scale < 1.0:
        raise ValueError(f"reaching_scale={reaching_scale!r}: need 0 <= value < 1")
    dataset.select_columns(adapter.cfg.columns)
    rows = dataset.rows[::stride]
    parts = defaultdict(list)
    for chunk in rows.split(batch):
        w = dataset.windows(chunk, adapter.cfg.window)
        joint, body = adapter(w.get(HISTORY), w.get(HISTORY_MASK))
        scales = w.get(JOINT_LIMIT_SCALE)  # [B, 4]
        est, true = (_leg_widths(x, adapter.cfg.columns) for x in (joint, w.get(JOINT_PARAMS)))
        leg = scales.argmin(-1, keepdim=True)
        restricted = scales.gather(-1, leg).squeeze(-1)
        intact = restricted >= 1.0
        width_err = torch.where(
            intact, (est - true).mean(-1), (est - true).gather(-1, leg).squeeze(-1)
        )
        parts["width"].append(width_err)
        parts["mass"].append((body - w.get(BODY_TARGET)).squeeze(-1) * MASS_SCALE)
        parts["scale"].append(restricted)
        parts["offset"].append(w.get(TRUNK_MASS_OFFSET).squeeze(-1))
        parts["traj"].append(w.get(TRAJ))
    d = {k: torch.cat(v) for k, v in parts.items()}
    klass = torch.where(
        d["scale"] >= 1.0, 2, torch.where(d["scale"] <= reaching_scale + 1e-6, 0, 1)
    )

    def table(key: torch.Tensor, values, names) -> dict:
        out = {}
        for v, name in zip(values, names, strict=True):
            pick = key == v
            if pick.any():
                out[name] = {q: _summary(d[q][pick], d["traj"][pick]) for q in ("width", "mass")}
        return out

    def by_value(values: torch.Tensor) -> dict:
        grid = sorted(set(values.tolist()))
        return table(values, grid, [repr(round(v, 4)) for v in grid])

    by_scale = by_value(d["scale"].round(decimals=4))
    by_offset = by_value(d["offset"].round(decimals=4))
    by_class = table(klass, range(len(CLASSES)), CLASSES)
    return {
        "reaching_scale": reaching_scale,
        "stride": stride,
        "by_scale": by_scale,
        "by_mass_offset": by_offset,
        "by_class": by_class,
    }


def checkpoint_body_errors(checkpoint, dataset_dir, stride: int = 5) -> dict:
    """:func:`body_errors` of an adapter checkpoint on a dataset folder's validation split."""
    adapter, _ = load_adapter(checkpoint)
    val = EmbodimentDataset(dataset_dir, "val", verify=False)
    return body_errors(adapter.module, val, stride=stride)
