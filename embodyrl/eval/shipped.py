"""Evaluate a shipped model on its own card in one short command.

``checkpoint=base_policy`` (a zoo name, :mod:`embodyrl.zoo`) resolves to the verified file,
and, unless given on the command line, the evaluation takes the card's conditions,
descriptions and criteria from the condition set of the same name
(``configs/conditions/base_policy.yaml``: ``conditions:``, ``descriptions:``, ``criteria:``).
``adapter=adapter_explicit`` resolves the same way.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import yaml

from embodyrl.tasks.conditions import CONDITIONS_DIR
from embodyrl.tasks.criteria import set_criteria
from embodyrl.zoo import MODELS, model_path

__all__ = ["card_defaults", "given_keys"]

#: Evaluation keys a card's condition set fills when the command line leaves them alone.
CARD_KEYS = ("eval_conditions", "descriptions", "criteria")


def given_keys(overrides: Sequence[str]) -> set[str]:
    """The top-level keys a list of Hydra overrides sets (``~criteria``, ``+criteria=``...)."""
    return {o.lstrip("+~").split("=", 1)[0].split(".", 1)[0] for o in overrides}


def card_defaults(cfg: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """``cfg`` with zoo names resolved to files and the card's evaluation settings filled in
    (only those the ``overrides`` do not set)."""
    out = dict(cfg)
    name = out.get("checkpoint")
    if isinstance(out.get("adapter"), str) and out["adapter"] in MODELS:
        out["adapter"] = str(model_path(out["adapter"], kind="adapter"))
    if not (isinstance(name, str) and name in MODELS):
        return out
    out["checkpoint"] = str(model_path(name, kind="policy"))
    card = CONDITIONS_DIR / f"{name}.yaml"
    if not card.is_file():
        return out
    spec = yaml.safe_load(card.read_text()) or {}
    given = given_keys(overrides)
    if "eval_conditions" not in given:
        out["eval_conditions"] = [name]
    if "descriptions" not in given and "descriptions" in spec:
        out["descriptions"] = list(spec["descriptions"])
    if "criteria" not in given:
        out["criteria"] = set_criteria(name) if "criteria" in spec else {}
    return out
