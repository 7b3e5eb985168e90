"""Staged pipelines: one command rebuilds a shipped model from scratch, resumable across stages.

A pipeline (``configs/pipeline/<name>.yaml``) is a list of stages; each stage is one recipe
run (``ppo_urma``, ``collect`` or ``adapter_sl``) with its command-line overrides, composed
exactly as the recipe composes them. Stage ``k`` starts from stage ``k - 1``'s output
(``init_from=`` its checkpoint, or ``base_policy=``/``dataset=``/``adapter=`` for the adapter
stages). Each stage writes under ``<run_dir>/<k>_<stage>/``; ``<run_dir>/pipeline.json`` records
which stages are done, so running the same command again skips them and resumes the stage a
kill interrupted from its own checkpoint (PPO ``latest.pt``, the adapter run's ``latest.pt``,
the collection's finished trajectories).

Two shapes: ``stages:`` lists PPO stages (the base policy's eight), and an adapter pipeline
gives ``collect``/``train`` overrides plus ``rounds``: round 1 collects with the Oracle and
trains; each further round either collects with the previous round's adapter in the loop and
trains on the union (``round_data: adaptive``, RMA's second round with DAgger's aggregation)
or trains again on round 1's data (``round_data: reuse``), both from the previous adapter.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from embodyrl.config_utils import refuse_unknown_keys, to_plain
from embodyrl.io import atomic_write
from embodyrl.pipeline_span import PipelineSpan, pipeline_span
from embodyrl.signals import Interrupted

__all__ = [
    "PIPELINE_STATE",
    "Stage",
    "default_runners",
    "expand_stages",
    "hydra_compose",
    "refuse_keys_the_recipe_lacks",
    "pipeline_spec",
    "quickstart_wanted",
    "run_pipeline",
    "stage_command",
]

PIPELINE_STATE = "pipeline.json"
RECIPES = ("ppo_urma", "collect", "adapter_sl")
ROUND_DATA = ("adaptive", "reuse")


@dataclass
class Stage:
    """One recipe run of a pipeline (``overrides``: Hydra strings; ``uses``: the earlier
    stages whose outputs it reads, by the override key that receives them)."""

    name: str
    recipe: str
    overrides: list[str] = field(default_factory=list)
    uses: dict[str, str | list[str]] = field(default_factory=dict)


def _fail(key: str, value: Any, allowed: str) -> None:
    raise ValueError(f"pipeline.{key}={value!r} is not valid: {allowed}")


def _overrides(spec: Mapping[str, Any], key: str) -> list[str]:
    value = spec.get(key) or []
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        _fail(key, value, "a list of Hydra override strings")
    return list(value)


def expand_stages(spec: Mapping[str, Any]) -> list[Stage]:
    """The flat stage list of a pipeline config (validated; errors name the key)."""
    if "stages" in spec:
        stages = spec["stages"]
        if not isinstance(stages, list) or not stages:
            _fail("stages", stages, "a non-empty list of {name, overrides}")
        out = []
        for i, s in enumerate(stages):
            if not isinstance(s, Mapping) or not isinstance(s.get("name"), str):
                _fail(f"stages[{i}]", s, "a mapping with a name and overrides")
            recipe = s.get("recipe", "ppo_urma")
            if recipe != "ppo_urma":
                _fail(f"stages[{i}].recipe", recipe, "stages: lists PPO stages (ppo_urma)")
            uses = {"init_from": out[-1].name} if out else {}
            out.append(Stage(s["name"], recipe, _overrides(s, "overrides"), uses))
        return out
    rounds = spec.get("rounds", 1)
    if not isinstance(rounds, int) or isinstance(rounds, bool) or rounds < 1:
        _fail("rounds", rounds, "an integer >= 1")
    round_data = spec.get("round_data", "adaptive")
    if round_data not in ROUND_DATA:
        _fail("round_data", round_data, f"one of {ROUND_DATA}")
    stages = [
        Stage("collect_r1", "collect", _overrides(spec, "collect")),
        Stage("train_r1", "adapter_sl", _overrides(spec, "train"), {"dataset": "collect_r1"}),
    ]
    for r in range(2, rounds + 1):
        data: list[str] = ["collect_r1"]
        if round_data == "adaptive":
            stages.append(
                Stage(
                    f"collect_r{r}",
                    "collect",
                    ["policy=adaptive", *_overrides(spec, "round_collect")],
                    {"adapter": f"train_r{r - 1}"},
                )
            )
            data = [f"collect_r{q}" for q in range(1, r + 1)]
        uses = {"dataset": data, "init_from": f"train_r{r - 1}"}
        stages.append(Stage(f"train_r{r}", "adapter_sl", _overrides(spec, "round_train"), uses))
    return stages


def stage_folder(run_dir: Path, index: int, name: str) -> Path:
    """The folder of stage ``index`` (from 0) called ``name`` under a pipeline's run folder."""
    return run_dir / f"{index + 1}_{name}"


def _output(run_dir: Path, index: int, stage: Stage) -> Path:
    """The file or folder a finished stage hands on."""
    from embodyrl.checkpoint import BEST, run_latest

    d = stage_folder(run_dir, index, stage.name)
    return {"ppo_urma": run_latest(d), "collect": d, "adapter_sl": d / BEST}[stage.recipe]


def _inputs(stages: Sequence[Stage], run_dir: Path, stage: Stage, base: str | None) -> list[str]:
    """The overrides that hand earlier stages' outputs (and the base policy) to ``stage``."""
    index = {s.name: i for i, s in enumerate(stages)}

    def out(name: str) -> str:
        return str(_output(run_dir, index[name], stages[index[name]]))

    args = []
    for key, names in stage.uses.items():
        if isinstance(names, list):
            args.append(f"{key}=[{','.join(out(n) for n in names)}]" if len(names) > 1 else
                        f"{key}={out(names[0])}")  # fmt: skip
        else:
            args.append(f"{key}={out(names)}")
    if base is not None and stage.recipe in ("collect", "adapter_sl"):
        args.append(f"base_policy={base}")
    if stage.recipe == "collect":
        args.append(f"out_dir={stage_folder(run_dir, index[stage.name], stage.name)}")
    return args


def stage_command(stage: Stage, overrides: Sequence[str]) -> str:
    """The shell command that runs ``stage`` alone (what lineage files record)."""
    quoted = [f"'{o}'" if any(c in o for c in "[]{}, ") else o for o in overrides]
    return " ".join([f"python recipes/{stage.recipe}.py", *quoted])


def _load_state(path: Path, names: list[str]) -> dict:
    if not path.is_file():
        return {"stages": names, "done": []}
    state = json.loads(path.read_text())
    if state.get("stages") != names:
        raise ValueError(
            f"{path} belongs to a pipeline with stages {state.get('stages')}, not {names}: "
            "give this pipeline its own pipeline.run_dir"
        )
    return state


Runner = Callable[[dict, Path], bool]
"""``runner(cfg, stage_dir) -> finished``: runs one stage (resuming from what ``stage_dir``
holds); False when it is not finished, so the pipeline stops there too (a PPO stage is finished
at its frames, its time budget or its criteria; an adapter stage at its steps, early stopping
or its time budget; a collection when every trajectory is in). A stage
stopped by a signal raises :class:`~embodyrl.signals.Interrupted` (after its save): it is not
done, and the command exits with 128 + the signal."""


def ppo_runner(make_evaluator: Callable[[dict], Any] | None = None) -> Runner:
    """PPO stages: a new run (``init_from`` the previous stage) or, when the stage folder
    holds a checkpoint, that run resumed with its own config."""
    from embodyrl.checkpoint import load_checkpoint, run_latest
    from embodyrl.training.ppo import PPOTrainer

    def run(cfg: dict, stage_dir: Path) -> bool:
        latest = run_latest(stage_dir)
        if latest.is_file():
            cfg = {**load_checkpoint(latest)["config"], "resume": str(latest), "init_from": None}
        evaluator = make_evaluator(cfg) if make_evaluator is not None else None
        trainer = PPOTrainer(cfg, stage_dir, evaluator)
        trainer.train()
        if trainer.interrupted is not None:
            raise Interrupted(trainer.interrupted, "the stage")
        return trainer.stop_reason() is not None  # its frames, its time budget or its criteria

    return run


def collect_runner(cfg: dict, stage_dir: Path) -> bool:
    """Collection stages (a rerun keeps the finished trajectories)."""
    import torch

    from embodyrl.config_utils import dataclass_from_dict
    from embodyrl.data import CollectConfig, Collection

    values = dict(cfg)
    torch.set_num_threads(int(values.pop("torch_threads", 1) or 1))
    card = Collection(dataclass_from_dict(CollectConfig, values, "collect")).run()
    counts = card["counts"]
    return counts["trajectories_finished"] >= counts["trajectories_planned"]


def adapter_runner(cfg: dict, stage_dir: Path) -> bool:
    """Supervised adapter stages (``stage_dir/latest.pt``: continued). Done at its step
    budget, early stopping or its time budget (``train.max_minutes``, over all sessions)."""
    import torch

    from embodyrl.training.adapter_sl import train_adapter

    if cfg.get("threads"):
        torch.set_num_threads(int(cfg["threads"]))
    result = train_adapter(cfg, stage_dir)
    if result.get("signal") is not None:
        raise Interrupted(result["signal"], "the stage")
    return True


def default_runners(make_evaluator: Callable[[dict], Any] | None = None) -> dict[str, Runner]:
    """The runner of each recipe a pipeline stage may name."""
    return {"ppo_urma": ppo_runner(make_evaluator), "collect": collect_runner,
            "adapter_sl": adapter_runner}  # fmt: skip


def hydra_compose(recipe: str, overrides: list[str]) -> dict:
    """A recipe's plain config, composed as its command line would (inside a Hydra app its
    search path; elsewhere the package's config folder)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from embodyrl.paths import config_dir

    if GlobalHydra.instance().is_initialized():
        cfg = compose(config_name=recipe, overrides=overrides)
    else:
        with initialize_config_dir(str(config_dir()), version_base="1.3"):
            cfg = compose(config_name=recipe, overrides=overrides)
    plain = to_plain(cfg)
    plain.pop("hydra", None)
    plain.pop("pipeline", None)
    return plain


def refuse_keys_the_recipe_lacks(cfg: dict, recipe: str) -> None:
    """:func:`~embodyrl.config_utils.refuse_unknown_keys` against ``recipe``'s own config,
    composed with no overrides (so ``+trails=10`` is named before any work)."""
    refuse_unknown_keys(cfg, hydra_compose(recipe, []), recipe)


def pipeline_spec(name: str) -> dict:
    """The pipeline config ``configs/pipeline/<name>.yaml`` (as ``pipeline=<name>`` gives it)."""
    import yaml

    from embodyrl.paths import config_dir

    path = config_dir() / "pipeline" / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in path.parent.glob("*.yaml"))
        raise ValueError(f"pipeline={name!r} is not a pipeline config; known: {known}")
    return yaml.safe_load(path.read_text())


def quickstart_wanted(cfg: Mapping[str, Any], overrides: Sequence[str]) -> bool:
    """``recipes/adapter_sl.py`` with no arguments and no dataset at its default path: run the
    quick start (``configs/pipeline/quickstart.yaml``) instead of failing on the dataset."""
    dataset = cfg.get("dataset")
    return not list(overrides) and isinstance(dataset, str) and not Path(dataset).exists()


def run_pipeline(
    spec: Mapping[str, Any],
    runners: Mapping[str, Runner] | None = None,
    *,
    compose: Callable[[str, list[str]], dict] = hydra_compose,
    progress: Callable[[str], None] = print,
) -> Path | None:
    """Run (or continue) the pipeline ``spec``; returns its final output, or None when a
    stage stopped before its end (run the same command again to continue). A stage stopped
    by a signal raises :class:`~embodyrl.signals.Interrupted` after its save; the recipes
    then exit with 128 + the signal.

    ``compose(recipe, overrides)`` returns the recipe's plain config; ``runners[recipe]``
    (default :func:`default_runners`) runs one stage. ``spec["base_policy"]``: a zoo name or a
    path, for adapter pipelines.
    """
    from embodyrl.zoo import resolve

    spec = to_plain(spec)
    runners = default_runners() if runners is None else runners
    stages = expand_stages(spec)
    missing = sorted({s.recipe for s in stages} - set(runners))
    if missing:
        raise ValueError(f"no runner for recipe(s) {missing} (have {sorted(runners)})")
    run_dir = Path(spec.get("run_dir") or f"runs/pipelines/{spec.get('name', 'pipeline')}")
    run_dir.mkdir(parents=True, exist_ok=True)
    state_path = run_dir / PIPELINE_STATE
    state = _load_state(state_path, [s.name for s in stages])
    base = (
        str(resolve(spec["base_policy"], "policy", "pipeline.base_policy"))
        if spec.get("base_policy")
        else None
    )
    overrides = [[*s.overrides, *_inputs(stages, run_dir, s, base)] for s in stages]
    configs = [compose(s.recipe, o) for s, o in zip(stages, overrides, strict=True)]  # all first
    size = [float(c.get("total_frames") or c.get("trajectories") or 1) for c in configs]
    for i, stage in enumerate(stages):
        share = sum(size[:i]) / sum(size)
        head = (
            f"[pipeline {spec.get('name', '')}] stage {i + 1}/{len(stages)} {stage.name} "
            f"({share:.0%} of the pipeline before it)"
        )
        if stage.name in state["done"]:
            progress(f"{head}: done")
            continue
        progress(f"{head}: {stage_command(stage, overrides[i])}")
        stage_dir = stage_folder(run_dir, i, stage.name)
        span = PipelineSpan(
            f"{spec.get('name', '')} {i + 1}/{len(stages)} {stage.name}",
            share,
            size[i] / sum(size),
            sum(size[i + 1 :]) if all(c.get("total_frames") for c in configs[i + 1 :]) else None,
        )
        try:
            with pipeline_span(span):
                finished = runners[stage.recipe](configs[i], stage_dir)
        except Interrupted as stop:  # named by its stage, for the recipe's last line
            raise Interrupted(stop.signum, head.split(" (")[0]) from None
        if not finished:
            progress(f"{head}: stopped before its end; run the same command again to continue")
            return None
        state.setdefault("commands", {})[stage.name] = stage_command(stage, overrides[i])
        state["done"].append(stage.name)
        atomic_write(state_path, json.dumps(state, indent=2) + "\n")
    progress(f"[pipeline {spec.get('name', '')}] all {len(stages)} stages done: {run_dir}")
    return _output(run_dir, len(stages) - 1, stages[-1])
