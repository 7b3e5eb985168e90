"""Inference checkpoints: what a shipped model needs to act, nothing a training run carries.

A training checkpoint (``embodyrl.training.run_state``) holds the optimiser, the env's physics,
the collector's carried tensordict and the RNGs, so that a run resumes exactly; a user loading
a model needs none of it. :func:`to_inference` keeps the weights, the module's config and the
env config it was trained with (the run's whole config), its counters and commits, and names
the training checkpoint it came from by sha256 (``converted_from``). Both formats load through
:func:`embodyrl.modules.loading.load_policy` and :func:`embodyrl.modules.adapters.load_adapter`;
``resume=`` of one is refused, pointing to ``init_from=``
(:func:`embodyrl.training.resume.check_resumable`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from embodyrl.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from embodyrl.io import file_md5, file_sha256

__all__ = [
    "ADAPTER_FORMAT",
    "FORMAT_KEY",
    "POLICY_FORMAT",
    "checkpoint_digests",
    "convert_checkpoint",
    "is_inference",
    "to_inference",
]

FORMAT_KEY = "format"
POLICY_FORMAT = "embodyrl.policy.inference/1"
ADAPTER_FORMAT = "embodyrl.adapter.inference/1"

#: What each kind keeps (the rest of a training checkpoint is dropped).
_KEEP = {
    POLICY_FORMAT: ("actor", "critic", "config", "counters", "init_from", "commits", "machines"),
    ADAPTER_FORMAT: (
        "adapter_config", "adapter", "config", "dataset", "features", "base_policy", "commits",
        "machines", "step", "best", "best_metrics", "metrics", "wall_clock_s", "stopped",
    ),
}  # fmt: skip


def is_inference(state: Mapping[str, Any]) -> bool:
    """Whether a checkpoint dict is an inference checkpoint (either kind)."""
    return state.get(FORMAT_KEY) in _KEEP


def _kind(state: Mapping[str, Any], path: str | os.PathLike) -> str:
    if "actor" in state and "config" in state:
        return POLICY_FORMAT
    if "adapter" in state and "adapter_config" in state:
        return ADAPTER_FORMAT
    raise CheckpointError(
        f"{path} is neither a PPO checkpoint (actor, config) nor an adapter checkpoint "
        f"(adapter, adapter_config): its entries are {sorted(state)}"
    )


def to_inference(
    state: Mapping[str, Any], source_sha256: str, *, source: str = "", source_md5: str = ""
) -> dict[str, Any]:
    """The inference form of a training checkpoint dict (``source_sha256``, ``source_md5``:
    the training file's digests; evaluations name a checkpoint by its md5)."""
    if is_inference(state):
        return dict(state)
    kind = _kind(state, source or "checkpoint")
    out = {k: state[k] for k in _KEEP[kind] if k in state}
    out[FORMAT_KEY] = kind
    out["converted_from"] = {"path": source, "sha256": source_sha256, "md5": source_md5}
    return out


def convert_checkpoint(
    src: str | os.PathLike,
    dst: str | os.PathLike,
    *,
    base_policy: str | os.PathLike | None = None,
    trusted: bool = False,
) -> dict[str, Any]:
    """Write the inference form of the checkpoint ``src`` to ``dst``; returns it.

    ``base_policy``: for an adapter, the (converted) base policy it now ships with: it must
    have been converted from the policy the adapter recorded (by sha256), and the adapter's
    record is rewritten to name the converted file (the old digest is kept as
    ``converted_from_sha256``), so :func:`embodyrl.modules.adaptive_policy.load_adaptive_policy`
    accepts the shipped pair.
    """
    state = load_checkpoint(src, trusted=trusted)
    inference = to_inference(state, file_sha256(src), source=str(src), source_md5=file_md5(src))
    if base_policy is not None and inference[FORMAT_KEY] == ADAPTER_FORMAT:
        inference["base_policy"] = _rebased(inference.get("base_policy") or {}, base_policy)
    save_checkpoint(dst, inference)
    return inference


def checkpoint_digests(path: str | os.PathLike, digest=file_sha256) -> set[str]:
    """``path``'s own digest and, for an inference checkpoint, its training checkpoint's
    (``digest`` is :func:`~embodyrl.io.file_sha256` or :func:`~embodyrl.io.file_md5`): both name
    the same weights, so either identifies the policy a result was measured on."""
    source = load_checkpoint(path).get("converted_from") or {}
    key = "sha256" if digest is file_sha256 else "md5"
    return {digest(path), *([source[key]] if source.get(key) else [])}


def _rebased(recorded: Mapping[str, Any], base_policy: str | os.PathLike) -> dict[str, Any]:
    """The adapter's base-policy record, pointed at the converted ``base_policy``."""
    policy = load_checkpoint(base_policy)
    origin = (policy.get("converted_from") or {}).get("sha256")
    own = file_sha256(base_policy)
    if recorded.get("sha256") not in (origin, own):
        raise CheckpointError(
            f"the adapter was trained on base policy sha256 {str(recorded.get('sha256'))[:12]}, "
            f"but {base_policy} (sha256 {own[:12]}) was converted from "
            f"{str(origin)[:12]}: not the same policy"
        )
    return {
        "path": str(base_policy),
        "sha256": own,
        "converted_from_sha256": recorded.get("sha256"),
    }
