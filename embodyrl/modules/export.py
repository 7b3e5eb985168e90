"""A policy's mean action as a ``torch.export`` program: plain tensors in, action out.

The TensorDict policies (the adaptive policy: history -> adapter -> URMA; the oracle URMA
actor) read named keys; :class:`MeanAction` takes them as positional tensors in the order of
:attr:`MeanAction.in_keys` and returns the distribution's mean (``loc``: the deterministic
action an evaluation runs). :func:`export_mean_action` traces it with ``torch.export`` (batch
size dynamic), :func:`save_exported` / :func:`load_exported` write and read the ``.pt2`` file
(an archive that would run code when read or called is refused first:
:mod:`embodyrl.modules.program_check`).

    actor, _ = zoo.load_adaptive_policy("base_policy", "adapter_explicit")
    program = export_mean_action(actor)
    save_exported(program, "runs/export/adaptive_policy.pt2")
    action = load_exported("runs/export/adaptive_policy.pt2")(*example_inputs(actor))
"""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import NestedKey, TensorDict
from torch import nn

from embodyrl.keys import BODY_STATE, HISTORY, HISTORY_MASK, JOINT_STATE, LOC
from embodyrl.modules.adapters import Adapter, go2_structure
from embodyrl.modules.program_check import check_program_archive
from embodyrl.modules.urma import URMAActorCore

__all__ = [
    "MeanAction",
    "example_inputs",
    "input_shapes",
    "max_abs_difference",
    "write_export",
    "export_mean_action",
    "load_exported",
    "save_exported",
]


class MeanAction(nn.Module):
    """``policy`` (a ``ProbabilisticActor``) as ``forward(*tensors) -> mean action [B, J]``."""

    def __init__(self, policy: nn.Module) -> None:
        super().__init__()
        self.net = policy.module[0]  # the TensorDictSequential that writes loc and scale
        self.in_keys: list[NestedKey] = list(policy.in_keys)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        if len(inputs) != len(self.in_keys):
            raise ValueError(
                f"expected {len(self.in_keys)} inputs {self.in_keys}, got {len(inputs)}"
            )
        td = TensorDict({}, batch_size=inputs[0].shape[:1])
        for key, value in zip(self.in_keys, inputs, strict=True):
            td.set(key, value)
        return self.net(td).get(LOC)


def _find(root: nn.Module, cls: type) -> nn.Module | None:
    return next((m for m in root.modules() if isinstance(m, cls)), None)


def input_shapes(policy: nn.Module) -> dict[NestedKey, tuple[tuple[int, ...], torch.dtype]]:
    """Per-sample shape and dtype of every input key of ``policy``, from its modules' configs."""
    core = _find(policy, URMAActorCore)
    if core is None:
        raise ValueError("the policy holds no URMA actor core: cannot tell its input shapes")
    adapter = _find(policy, Adapter)
    j = int(go2_structure().shape[0] if adapter is None else adapter.structure.shape[0])
    c = core.cfg
    known: dict[str, tuple[tuple[int, ...], torch.dtype]] = {
        JOINT_STATE: ((j, c.joint_state_dim), torch.float32),
        BODY_STATE: ((c.body_state_dim,), torch.float32),
        "joint_description": ((j, c.joint_desc_dim), torch.float32),
        "body_description": ((c.body_desc_dim,), torch.float32),
    }
    if adapter is not None:
        w, f = adapter.cfg.window, adapter.cfg.num_features
        known[HISTORY] = ((j, w, f), torch.float32)
        known[HISTORY_MASK] = ((w,), torch.bool)
    out = {}
    for key in policy.in_keys:
        leaf = key[-1] if isinstance(key, tuple) else key
        if leaf not in known:
            raise ValueError(f"input key {key!r}: no known shape; known: {sorted(known)}")
        out[key] = known[leaf]
    return out


def example_inputs(policy: nn.Module, batch: int = 1, seed: int = 0) -> tuple[torch.Tensor, ...]:
    """Random inputs of ``policy`` (normal floats, a history mask valid in its last half)."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for shape, dtype in input_shapes(policy).values():
        if dtype == torch.bool:
            mask = torch.zeros(batch, *shape, dtype=torch.bool)
            mask[..., shape[-1] // 2 :] = True
            out.append(mask)
        else:
            out.append(torch.randn(batch, *shape, generator=g))
    return tuple(out)


def export_mean_action(policy: nn.Module, batch: int = 2) -> torch.export.ExportedProgram:
    """``torch.export`` of :class:`MeanAction` of ``policy`` (eval mode, batch size dynamic)."""
    module = MeanAction(policy).eval()
    example = example_inputs(policy, batch)
    dim = torch.export.Dim("batch", min=1, max=65536)
    shapes = (tuple({0: dim} for _ in example),)  # one entry: the *inputs tuple
    with torch.no_grad():
        return torch.export.export(module, example, dynamic_shapes=shapes)


def save_exported(program: torch.export.ExportedProgram, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.export.save(program, path)
    return path


def load_exported(path: str | Path) -> nn.Module:
    """The exported program at ``path`` as a callable module, after
    :func:`~embodyrl.modules.program_check.check_program_archive` has found nothing in it
    that reading or calling it would run as code."""
    check_program_archive(path)
    return torch.export.load(Path(path)).module()


def max_abs_difference(
    program: nn.Module, policy: nn.Module, batches: tuple[int, ...] = (1, 7), seed: int = 1
) -> float:
    """Largest |exported - eager| mean action over random inputs of the given batch sizes."""
    eager = MeanAction(policy).eval()
    worst = 0.0
    with torch.no_grad():
        for b in batches:
            x = example_inputs(policy, b, seed)
            worst = max(worst, (program(*x) - eager(*x)).abs().max().item())
    return worst


def write_export(policy: nn.Module, path: str | Path, tolerance: float = 1e-5) -> dict:
    """Export ``policy``'s mean action to ``path`` (``.pt2``), reload it and compare it with
    the eager module; a difference above ``tolerance`` is a ``RuntimeError``. Returns what a
    user needs to call it: the input keys with their per-sample shapes, and the difference."""
    path = save_exported(export_mean_action(policy), path)
    diff = max_abs_difference(load_exported(path), policy)
    if diff > tolerance:
        raise RuntimeError(f"exported {path} differs from the eager policy by {diff:.3g}")
    inputs = [
        {"key": list(k) if isinstance(k, tuple) else k, "shape": ["B", *s], "dtype": str(d)}
        for k, (s, d) in input_shapes(policy).items()
    ]
    return {
        "file": str(path),
        "inputs": inputs,
        "output": "mean action [B, J]",
        "max_abs_diff": diff,
    }
