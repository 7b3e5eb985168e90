"""``import embodyrl`` makes torch's OpenMP threads sleep between parallel regions: it sets
OMP_WAIT_POLICY=PASSIVE only where it is unset and torch is not loaded yet."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

from embodyrl.omp import DEFAULT_WAIT_POLICY, choose_wait_policy


def test_unset_and_before_torch_it_chooses_passive():
    environ: dict[str, str] = {}
    assert choose_wait_policy(environ, modules={"numpy"}) == "PASSIVE" == DEFAULT_WAIT_POLICY
    assert environ == {"OMP_WAIT_POLICY": "PASSIVE"}


def test_a_policy_the_user_set_is_kept():
    environ = {"OMP_WAIT_POLICY": "ACTIVE"}
    assert choose_wait_policy(environ, modules=set()) is None
    assert environ == {"OMP_WAIT_POLICY": "ACTIVE"}


def test_after_torch_is_loaded_it_sets_nothing():
    environ: dict[str, str] = {}
    assert choose_wait_policy(environ, modules={"torch"}) is None
    assert environ == {}


def policy_seen_by_a_fresh_process(code: str, **extra: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"} | extra
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def test_import_embodyrl_sets_it_in_a_fresh_process_and_keeps_the_users():
    show = "import os; print(os.environ.get('OMP_WAIT_POLICY'))"
    assert policy_seen_by_a_fresh_process(f"import embodyrl; {show}") == "PASSIVE"
    assert policy_seen_by_a_fresh_process(f"import torch, embodyrl; {show}") == "None"
    seen = policy_seen_by_a_fresh_process(f"import embodyrl; {show}", OMP_WAIT_POLICY="ACTIVE")
    assert seen == "ACTIVE"


def first_import_line(tree, roots: set[str]) -> float:
    """The line of the first top-level import of a module under one of ``roots``."""
    for node in tree.body:
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        if any(n.split(".")[0] in roots for n in names):
            return node.lineno
    return float("inf")


def test_every_recipe_and_benchmark_imports_embodyrl_before_torch():
    root = Path(__file__).resolve().parents[1]
    scripts = sorted([*(root / "recipes").glob("*.py"), *(root / "benchmarks").glob("*.py")])
    assert len(scripts) > 10
    for recipe in scripts:
        tree = ast.parse(recipe.read_text())
        torch_line = first_import_line(tree, {"torch", "tensordict", "torchrl"})
        assert first_import_line(tree, {"embodyrl"}) < torch_line, recipe.name
