"""A top-level key a recipe does not have (``+trails=10``, which Hydra itself suggests for a
typo) is refused before any work, naming the key, its value and the keys the recipe has."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from embodyrl.config_utils import refuse_unknown_keys

ROOT = Path(__file__).resolve().parents[1]


def test_unknown_keys_are_named_with_their_values_and_the_recipes_keys():
    declared = {"trials": 100, "seed": 1, "hydra": {}}
    refuse_unknown_keys({"trials": 3, "hydra": {}}, declared, "demo")  # known keys pass
    with pytest.raises(ValueError) as e:
        refuse_unknown_keys({"trials": 3, "trails": 10, "zz": "a"}, declared, "demo")
    assert str(e.value) == (
        "unknown config keys ['trails', 'zz'] (trails=10, zz='a'); "
        "recipes/demo.py has ['seed', 'trials']"
    )


@pytest.mark.parametrize(
    "recipe, args",
    [
        ("evaluate_locomotion", ["checkpoint=base_policy"]),
        ("identifiability", ["checkpoint=base_policy"]),
        ("evaluate", ["experiment=hardware", "size=smoke"]),
        ("adapter_sweep", []),
    ],
)
def test_each_hydra_recipe_refuses_an_added_typo_before_any_work(tmp_path, recipe, args):
    out = tmp_path / "run"
    script = str(ROOT / "recipes" / f"{recipe}.py")
    cmd = [sys.executable, script, *args, "+trails=10", f"hydra.run.dir={out}"]
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
    assert done.returncode != 0
    assert f"unknown config keys ['trails'] (trails=10); recipes/{recipe}.py has [" in done.stderr
    assert not (tmp_path / "runs").exists() and not (tmp_path / "artifacts").exists()
