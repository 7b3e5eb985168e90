"""Shipped models by name: ``load_policy("base_policy")``, ``load_adapter("adapter_explicit")``.

Each name maps to one inference checkpoint (:mod:`embodyrl.inference`) under an artifacts
folder, with its sha256: a file that does not match is refused before it is loaded. Where the
files live: ``root=`` if given, else the ``EMBODYRL_ARTIFACTS`` environment variable, else the
``artifacts/`` folder of the source checkout this package runs from. A wheel does not carry
the weights (2.5 MB together): after ``pip install``, point ``EMBODYRL_ARTIFACTS`` at a
checkout's (or a release's) ``artifacts/`` folder.

    from embodyrl import zoo
    policy, _ = zoo.load_policy("base_policy")
    actor, _ = zoo.load_adaptive_policy("base_policy", "adapter_explicit")
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from embodyrl.io import verify_sha256

__all__ = [
    "MODELS",
    "ZooEntry",
    "artifacts_root",
    "load_adapter",
    "load_adaptive_policy",
    "load_policy",
    "model_path",
    "resolve",
]

ENV_VAR = "EMBODYRL_ARTIFACTS"


@dataclass(frozen=True)
class ZooEntry:
    """One shipped model: its folder under the artifacts root, file, kind and digest."""

    folder: str
    file: str
    kind: str  # policy | adapter
    sha256: str
    summary: str


MODELS: dict[str, ZooEntry] = {
    "nominal_policy": ZooEntry(
        "nominal_policy", "policy.pt", "policy",
        "51378db9440ccecf4315e59b673bd0ec1bfddf20bd2e3be6e89947dfe20e8b67",
        "URMA + PPO on the nominal Go2 (light randomisation)",
    ),
    "base_policy": ZooEntry(
        "base_policy", "policy.pt", "policy",
        "3cf807ebe14d6f5d9d622bce07de7cf57455228faddbb2dc38509d8beae97269",
        "URMA + PPO under embodiment randomisation, told its body",
    ),
    "adapter_explicit": ZooEntry(
        "adapter_explicit", "adapter.pt", "adapter",
        "411677a9249258738b187ed54232a4109ea9daa3402fdaf9b6797d56c423f9cd",
        "explicit LSTM adapter for base_policy (estimates the description)",
    ),
    "adapter_latent": ZooEntry(
        "adapter_latent", "adapter.pt", "adapter",
        "9726e11d1738fc1dc5c487d461f56b79fe954872e5d1ae71f1639e7723bcc143",
        "latent LSTM adapter for base_policy (predicts the per-joint latent)",
    ),
}  # fmt: skip


def artifacts_root(root: str | os.PathLike | None = None) -> Path:
    """The folder the shipped models are read from (see the module docstring)."""
    if root is not None:
        return Path(root)
    if os.environ.get(ENV_VAR):
        return Path(os.environ[ENV_VAR])
    checkout = Path(__file__).resolve().parents[2] / "artifacts"
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError(
        f"no artifacts folder: this install has no source checkout beside it; set {ENV_VAR} "
        "to a folder holding the shipped models (a checkout's artifacts/), or pass root="
    )


def model_path(
    name: str, root: str | os.PathLike | None = None, *, kind: str | None = None
) -> Path:
    """The verified file of the shipped model ``name`` (sha256 checked)."""
    if name not in MODELS:
        raise KeyError(f"unknown model {name!r}: the zoo has {sorted(MODELS)}")
    entry = MODELS[name]
    if kind is not None and entry.kind != kind:
        raise ValueError(f"{name!r} is a {entry.kind}, not a {kind}")
    path = artifacts_root(root) / entry.folder / entry.file
    if not path.is_file():
        raise FileNotFoundError(f"shipped model {name!r} not found at {path}")
    verify_sha256(path, entry.sha256, what=f"shipped model {name!r}")
    return path


def resolve(
    name_or_path: str | os.PathLike, kind: str | None = None, key: str | None = None
) -> Path:
    """A zoo name -> its verified file; any other string is taken as a path, which must
    exist (a ``FileNotFoundError`` naming the setting ``key``, the value and the zoo's
    models otherwise: a typo'd name)."""
    if isinstance(name_or_path, str) and name_or_path in MODELS:
        return model_path(name_or_path, kind=kind)
    path = Path(name_or_path)
    if not path.exists():
        names = sorted(n for n, e in MODELS.items() if kind is None or e.kind == kind)
        given = f"{key}={str(name_or_path)!r}" if key else repr(str(name_or_path))
        raise FileNotFoundError(
            f"{given} is neither a shipped {kind or 'model'} {names} nor a file"
        )
    return path


def load_policy(name: str, root: str | os.PathLike | None = None):
    """(the shipped URMA actor in eval mode, its checkpoint dict)."""
    from embodyrl.modules.loading import load_policy as _load

    return _load(model_path(name, root, kind="policy"))


def load_adapter(name: str, root: str | os.PathLike | None = None):
    """(the shipped adapter in eval mode, its checkpoint dict)."""
    from embodyrl.modules.adapters import load_adapter as _load

    return _load(model_path(name, root, kind="adapter"))


def load_adaptive_policy(
    policy: str, adapter: str, root: str | os.PathLike | None = None, **kwargs
):
    """(the adaptive policy: shipped adapter -> shipped base policy, its states)."""
    from embodyrl.modules.adaptive_policy import load_adaptive_policy as _load

    return _load(
        model_path(policy, root, kind="policy"), model_path(adapter, root, kind="adapter"), **kwargs
    )
