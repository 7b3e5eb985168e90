"""The layering of the package, from the import graph: every import under ``embodyrl/``
(module level, inside functions, under ``TYPE_CHECKING``) points to a lower rank or stays in
its own package; siblings of a rank never import each other; training and eval never meet."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "embodyrl"

# The brief's table. Core modules (rank 0) may import each other; every other package only
# itself and lower ranks. ``logging`` is core: the CSV/W&B logger that training and eval use.
CORE = (
    "__init__", "keys", "config_utils", "checkpoint", "provenance", "io", "logging", "inference",
    "paths", "gl", "omp", "locks", "signals", "pipeline_span",
)  # fmt: skip
RANKS = {
    **dict.fromkeys(CORE, 0),
    "robots": 1,
    "sim": 2,
    "envs": 3,
    "embodiment": 4,
    # adaptation/ (the history window the adapters and the implicit policy read) stands on
    # envs alone: tasks appends it (env.history_window), modules read its feature count.
    "adaptation": 4.5,
    "modules": 5,
    "tasks": 5,
    # data/ (dataset collection and storage) builds on tasks, modules and adaptation, and
    # both consumers import it: training (the adapter's supervised loop) and eval.
    "data": 5.5,
    # zoo/ (the shipped models by name) loads modules; eval, training and reports use it.
    "zoo": 5.5,
    "training": 6,
    "eval": 6,
    "reports": 7,
}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def unit(module: str) -> str:
    """The layer unit of ``embodyrl.<unit>...`` (a subpackage or a core module)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def imported_modules(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every ``embodyrl`` module the code of ``module`` imports, relative imports resolved."""
    here = module.split(".")
    package = here if is_package else here[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join([*base, *(node.module.split(".") if node.module else [])])
            else:
                target = node.module or ""
            found.add(target)
            found.update(f"{target}.{alias.name}" for alias in node.names)
    return {m for m in found if m == "embodyrl" or m.startswith("embodyrl.")}


def imports_of(path: Path) -> set[str]:
    source = path.read_text(encoding="utf-8")
    return imported_modules(source, module_name(path), path.name == "__init__.py")


def existing(module: str) -> bool:
    rel = Path(*module.split("."))
    return (PACKAGE.parent / rel).with_suffix(".py").is_file() or (
        PACKAGE.parent / rel / "__init__.py"
    ).is_file()


FILES = sorted(PACKAGE.rglob("*.py"))


def test_every_package_has_a_rank():
    units = {unit(module_name(p)) for p in FILES}
    assert units - set(RANKS) == set(), "new packages need a rank in the layering table"


def violations(module: str, targets: set[str]) -> list[str]:
    """The imports of ``module`` that do not point down or stay in its package."""
    me, bad = unit(module), []
    for target in sorted(t for t in targets if existing(t)):  # skip ``from pkg import name``
        other = unit(target)
        same = other == me or RANKS[me] == RANKS[other] == 0
        if not same and RANKS[other] >= RANKS[me]:
            bad.append(f"{target} (rank {RANKS[other]})")
    return bad


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PACKAGE.parent)))
def test_imports_point_down(path):
    module = module_name(path)
    bad = violations(module, imports_of(path))
    assert not bad, f"{module} (rank {RANKS[unit(module)]}) imports {', '.join(bad)}"


def test_training_and_eval_never_import_each_other():
    for path in FILES:
        me = unit(module_name(path))
        if me in ("training", "eval"):
            others = {unit(t) for t in imports_of(path) if existing(t)}
            assert ({"training", "eval"} - {me}).isdisjoint(others), module_name(path)


def test_lazy_relative_and_type_checking_imports_count():
    """The check cannot pass by missing imports: function-level, relative and
    ``TYPE_CHECKING`` imports are all seen, and each of them here is a violation."""
    source = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from embodyrl.eval import periodic\n"
        "def f():\n    from ..eval.plots import plot_learning_curves\n"
        "    import embodyrl.reports.model_card\n"
    )
    targets = imported_modules(source, "embodyrl.training.ppo")
    expected = {"embodyrl.eval.periodic", "embodyrl.eval.plots", "embodyrl.reports.model_card"}
    assert expected <= targets
    # embodyrl.eval, eval.periodic, eval.plots, reports.model_card
    assert len(violations("embodyrl.training.ppo", targets)) == 4
    assert violations("embodyrl.training.ppo", {"embodyrl.tasks.factory", "embodyrl.io"}) == []


def test_data_sits_between_rank_5_and_the_trainers():
    """training and eval may import data; data may import rank 5 but nothing above it."""
    assert violations("embodyrl.training.adapter_sl", {"embodyrl.data.dataset"}) == []
    assert violations("embodyrl.eval.rollout", {"embodyrl.data.dataset"}) == []
    assert violations("embodyrl.data.collect", {"embodyrl.tasks.factory"}) == []
    assert violations("embodyrl.data.collect", {"embodyrl.training.ppo"}) != []
    assert violations("embodyrl.modules.urma", {"embodyrl.data.dataset"}) != []


ROOT = PACKAGE.parent
SCRIPT_FOLDERS = ("recipes", "benchmarks", "experiments")


def script_imports(path: Path) -> set[str]:
    """Top-level module names a file outside the package imports (``from x.y import z``: x)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            found.add(node.module.split(".")[0])
    return found


def test_the_package_never_imports_recipes_benchmarks_or_experiments():
    for path in FILES:
        bad = script_imports(path) & set(SCRIPT_FOLDERS)
        assert not bad, f"{module_name(path)} imports {sorted(bad)}"


@pytest.mark.parametrize("folder", SCRIPT_FOLDERS)
def test_scripts_import_the_package_and_their_own_folder_only(folder):
    """Recipes and benchmarks stand on the package alone; a study imports the package and
    its own folder's modules, never a recipe, a benchmark or another study."""
    paths = sorted((ROOT / folder).rglob("*.py"))
    assert paths, f"no scripts under {folder}/"
    for path in paths:
        own = {p.stem for p in path.parent.glob("*.py")}
        for name in script_imports(path):
            assert name not in set(SCRIPT_FOLDERS) - {folder}, f"{path} imports {name}"
            if name == folder == "experiments":
                study = path.relative_to(ROOT / folder).parts[0]
                text = path.read_text(encoding="utf-8")
                assert f"experiments.{study}" in text, f"{path} imports another study"
        if folder != "experiments":
            assert not (script_imports(path) & own - {path.stem}) or folder == "benchmarks", path
