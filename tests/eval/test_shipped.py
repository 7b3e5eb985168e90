"""checkpoint=base_policy: a zoo name resolves to its verified file, and the card's condition
set supplies the conditions, descriptions and criteria the shipped evaluation used, unless the
command line sets them."""

from __future__ import annotations

import json
from pathlib import Path

from embodyrl.eval.descriptions import description_name
from embodyrl.eval.shipped import card_defaults
from embodyrl.tasks.conditions import resolve_conditions
from embodyrl.zoo import model_path

ROOT = Path(__file__).resolve().parents[2]
DEFAULTS = {"checkpoint": "base_policy", "adapter": None, "eval_conditions": ["hardware"],
            "descriptions": ["true"], "criteria": {"nominal": {"survival": ">= 0.9"}}}  # fmt: skip


def test_a_zoo_name_takes_the_cards_conditions_descriptions_and_criteria():
    cfg = card_defaults(DEFAULTS, ["checkpoint=base_policy"])
    assert cfg["checkpoint"] == str(model_path("base_policy"))
    shipped = json.loads((ROOT / "artifacts" / "base_policy" / "eval.json").read_text())
    names = [c.name for c in resolve_conditions(cfg["eval_conditions"])]
    assert names == list(shipped["results"])  # the conditions the card was evaluated on
    assert [description_name(d) for d in cfg["descriptions"]] == ["true", "nominal"]
    rules = {f"{c}/{m}" for c, metrics in cfg["criteria"].items() for m in metrics}
    assert rules == set(shipped["criteria"])  # the card's twelve criteria, by name


def test_the_command_line_wins_and_files_pass_through():
    given = card_defaults(DEFAULTS, ["checkpoint=base_policy", "eval_conditions=[hardware]",
                                     "~criteria", "+criteria={}"])  # fmt: skip
    assert given["eval_conditions"] == ["hardware"] and given["criteria"] == DEFAULTS["criteria"]
    assert [description_name(d) for d in given["descriptions"]] == ["true", "nominal"]
    path = {**DEFAULTS, "checkpoint": "runs/x/latest.pt", "adapter": "adapter_explicit"}
    out = card_defaults(path, [])
    assert out["checkpoint"] == "runs/x/latest.pt" and out["criteria"] == DEFAULTS["criteria"]
    assert out["adapter"] == str(model_path("adapter_explicit"))
