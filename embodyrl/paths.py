"""Where the package finds its YAML: the recipes' configs and the condition sets.

In a source checkout they are the repository's ``configs/``; an installed wheel carries the
same folder as package data, ``embodyrl/configs/`` (``pyproject.toml`` maps it).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["config_dir"]

_HERE = Path(__file__).resolve().parent


def config_dir() -> Path:
    """The config folder (``embodyrl/configs`` when installed, else ``<checkout>/configs``)."""
    packaged = _HERE / "configs"
    return packaged if packaged.is_dir() else _HERE.parent / "configs"
