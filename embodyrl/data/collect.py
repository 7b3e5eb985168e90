"""Collect the embodiment dataset: roll a policy over the grid, label every step with the truth.

Trajectories run in chunks of ``num_envs`` parallel envs (a fresh env per chunk, seeded by
the chunk's first trajectory id, so a chunk's data does not depend on what ran before it).
Each env holds one trajectory's grid embodiment (:class:`~embodyrl.data.grid.CollectionGrid`)
with the nuisance terms of the base policy's training (friction, gains, strength, pushes,
gravity, offsets, initial pose, sensor noise) drawn from their full ranges, or with those of
the evaluation band (``nuisance_terms="band"``); a robot that falls is reset and goes on in
the same embodiment, and so does one whose physics blew up (the card's ``episode_ends`` counts
both: ``falls``, ``blowups``). A finished chunk is written and recorded before the next starts,
so Ctrl-C or a kill loses only the chunk in flight and a rerun continues.
A collection holds its folder's lock (:class:`~embodyrl.locks.FolderLock`) from start to end:
a second collection into the same folder stops at once, naming the first one's PID. Each
chunk's disk space is reserved before it is written (a full disk is a named ``ENOSPC``, not a
``SIGBUS``), its values must be finite, and each trajectory's sha256 is recorded.

The acting policy is the base policy (``policy="oracle"``: it reads the true description)
or the adaptive policy (``policy="adaptive"``: adapter in the loop, RMA's second round);
either way the labels are the truth of the visited states.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType
from tqdm import tqdm

from embodyrl.adaptation import FEATURE_NAMES, HistoryWindow
from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.data.dataset import (
    BODY_TARGET,
    CARD,
    FEATURES,
    GRID_KEYS,
    JOINT_PARAMS,
    LATENT_TARGET,
    PROGRESS,
    STEP,
    STORED_COLUMNS,
    TRAJ,
    DatasetStorage,
    data_sha256,
    read_progress,
)
from embodyrl.data.grid import CollectionGrid, split_trajectories
from embodyrl.envs import Go2EnvConfig
from embodyrl.envs.description import column_indices
from embodyrl.io import file_sha256, read_json, write_json
from embodyrl.keys import (
    BLOWUP,
    BODY_DESCRIPTION,
    HISTORY,
    JOINT_DESCRIPTION,
    NEXT,
    STEP_COUNT,
    TERMINATED,
    embodiment_term,
)
from embodyrl.locks import FolderLock
from embodyrl.modules.adaptive_policy import load_adaptive_policy
from embodyrl.modules.loading import load_policy
from embodyrl.modules.urma import split_actor
from embodyrl.pipeline_span import pipeline_desc
from embodyrl.provenance import git_commit
from embodyrl.robots.go2 import constants as go2
from embodyrl.signals import safe_stderr
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.factory import make_env

POLICIES = ("oracle", "adaptive")
#: ``nuisance_terms`` by name: the evaluation band's ranges (``EvaluationBand.as_terms``).
BAND = "band"
EXPLORATION = {"deterministic": ExplorationType.DETERMINISTIC, "random": ExplorationType.RANDOM}
#: Config fields that define the data; a rerun into the same directory must keep them.
IDENTITY = ("trajectories", "steps", "seed", "val_fraction", "grid", "policy", "env",
            "nuisance_terms", "exploration")  # fmt: skip


@dataclass
class CollectConfig:
    """What to collect (``configs/collect.yaml`` mirrors it)."""

    out_dir: str = "runs/datasets/embodiment"
    base_policy: str = "artifacts/base_policy/policy.pt"
    policy: str = "oracle"  # which policy acts: POLICIES
    adapter: str | None = None  # adapter checkpoint for policy="adaptive"
    trajectories: int = 1440
    steps: int = 1000
    num_envs: int = 144
    seed: int = 0
    val_fraction: float = 0.2
    exploration: str = "deterministic"
    batch_steps: int = 50  # collector frames per env and batch (memory only)
    env: dict = field(default_factory=dict)  # overrides on the base policy's training env
    nuisance_terms: dict | str | None = None  # None: the base policy's training terms; BAND
    grid: dict = field(default_factory=dict)  # CollectionGrid fields
    threads: int | None = None

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"policy {self.policy!r} is not one of {list(POLICIES)}")
        if self.policy == "adaptive" and not self.adapter:
            raise ValueError("policy='adaptive' needs adapter=<adapter checkpoint>")
        if self.exploration not in EXPLORATION:
            raise ValueError(f"exploration {self.exploration!r} is not one of {list(EXPLORATION)}")
        if isinstance(self.nuisance_terms, str) and self.nuisance_terms != BAND:
            raise ValueError(
                f"nuisance_terms {self.nuisance_terms!r} is not {BAND!r} (the evaluation band), "
                "a mapping of terms or null (the base policy's training terms)"
            )
        for name in ("trajectories", "steps", "num_envs", "batch_steps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


def training_setup(policy_state: Mapping[str, Any], cfg: CollectConfig) -> tuple[dict, dict]:
    """(env config, nuisance terms) as in the base policy's training, with ``cfg``'s overrides;
    the grid's two terms are taken out (the grid fixes them)."""
    trained = policy_state.get("config", {})
    env_cfg = {**(to_plain(trained.get("env")) or {}), **cfg.env}
    terms = cfg.nuisance_terms
    if terms == BAND:
        terms = EvaluationBand().as_terms()
    elif terms is None:
        terms = (to_plain(trained.get("randomization")) or {}).get("terms", {}) or {}
    terms = {k: v for k, v in terms.items() if k not in GRID_KEYS}
    return env_cfg, terms


def _added_ends(previous: Mapping[str, Any], ends: Mapping[str, int] | None) -> dict | None:
    """The card's falls and blow-ups with a chunk's ``ends`` added; None (unknown) when the
    previous card has finished trajectories but predates the count."""
    if "episode_ends" not in previous:
        if (previous.get("counts") or {}).get("trajectories_finished"):
            return None
        previous = {"episode_ends": {"falls": 0, "blowups": 0}}
    before = previous["episode_ends"]
    if before is None:
        return None
    return {k: before[k] + (ends or {}).get(k, 0) for k in before}


def step_rows(batch: TensorDict, encoder: torch.nn.Module) -> TensorDict:
    """The dataset rows of a collector batch [n, t]: features of the newest step and the
    truth of its observation."""
    joint = batch.get(JOINT_DESCRIPTION)
    with torch.no_grad():
        latent = encoder(joint)
    return TensorDict(
        {
            STEP: batch.get(STEP_COUNT)[..., 0],
            FEATURES: batch.get(HISTORY)[..., -1, :],
            JOINT_PARAMS: joint[..., column_indices(STORED_COLUMNS)],
            BODY_TARGET: batch.get(BODY_DESCRIPTION),
            LATENT_TARGET: latent,
            **{name: batch.get(embodiment_term(name)) for name in GRID_KEYS},
        },
        batch_size=batch.batch_size,
    )


class Collection:
    """One dataset directory being filled (see the module docstring)."""

    def __init__(self, cfg: CollectConfig) -> None:
        self.cfg = cfg
        self.root = Path(cfg.out_dir)
        self.grid = dataclass_from_dict(CollectionGrid, cfg.grid, "grid")
        policy, state = load_policy(cfg.base_policy)
        encoder, core = split_actor(policy)
        self.encoder, self.latent_dim = encoder.module, core.module.cfg.latent_dim
        self.window = 1  # the oracle needs no history: store each step's features only
        if cfg.policy == "adaptive":
            policy, states = load_adaptive_policy(cfg.base_policy, cfg.adapter)
            self.window = int(states["adapter"]["adapter_config"]["window"])
        self.actor = policy
        self.env_cfg, self.terms = training_setup(state, cfg)
        env_cfg = dataclass_from_dict(Go2EnvConfig, self.env_cfg, "env")
        # the scales the features are computed with: deploy with the same HistoryWindow
        self.feature_scales = {
            "action_scale": env_cfg.action_scale,
            "joint_pos_scale": env_cfg.obs_scales.joint_pos,
        }
        self.split = split_trajectories(cfg.trajectories, cfg.val_fraction)
        self.card = self._card()
        self.storage: DatasetStorage | None = None  # opened by run(), under the folder's lock
        self.chunk_ends = {"falls": 0, "blowups": 0}  # of the chunk collect_chunk rolled last

    def _card(self) -> dict:
        cfg = asdict(self.cfg)
        card = {
            "config": cfg,
            "base_policy": {
                "path": self.cfg.base_policy,
                "sha256": file_sha256(self.cfg.base_policy),
            },
            "adapter": None,
            "grid": self.grid.describe(),
            "split": self.split,
            "steps_per_trajectory": self.cfg.steps,
            "latent_dim": self.latent_dim,
            "joint_param_columns": list(STORED_COLUMNS),
            "features": {"names": list(FEATURE_NAMES), **self.feature_scales},
            "env": self.env_cfg,
            "nuisance_terms": self.terms,
        }
        if self.cfg.adapter:
            card["adapter"] = {"path": self.cfg.adapter, "sha256": file_sha256(self.cfg.adapter)}
        self._check_card(card)
        return card

    def _check_card(self, card: dict) -> None:
        old_path = self.root / CARD
        if old_path.is_file():
            self._check_same(read_json(old_path, "dataset card"), card)

    def _check_same(self, old: dict, new: dict) -> None:
        diff = [k for k in IDENTITY if old["config"].get(k) != new["config"].get(k)]
        if old.get("joint_param_columns") != new["joint_param_columns"]:
            diff.append(f"joint_param_columns ({old.get('joint_param_columns')} on disk)")
        if old["base_policy"]["sha256"] != new["base_policy"]["sha256"]:
            diff.append("base_policy (sha256 " + old["base_policy"]["sha256"][:12] + " on disk)")
        if diff:
            raise ValueError(
                f"{self.root} holds a dataset made with different {diff}; "
                "rerun with its settings to continue it, or pick a new out_dir"
            )

    def run(self) -> dict:
        """Collect every unfinished trajectory, holding the folder's lock; returns the final
        card."""
        with FolderLock(self.root, "dataset folder"):
            self._check_card(self.card)  # again: another run may have written it meanwhile
            self.storage = DatasetStorage(
                self.root, self.split, self.cfg.steps, go2.NUM_JOINTS, self.latent_dim
            )
            done = set(self.storage.finished())
            todo = [k for k in range(self.cfg.trajectories) if k not in done]
            n = self.cfg.num_envs
            if todo:  # a full disk stops here, before the card or any row is written
                self.storage.reserve(todo[:n])
            self.write_card(0.0)
            with tqdm(
                total=self.cfg.trajectories,
                initial=len(done),
                unit="traj",
                desc=pipeline_desc(),
                file=safe_stderr(),
            ) as bar:
                for chunk in (todo[i : i + n] for i in range(0, len(todo), n)):
                    started = time.time()
                    self.storage.reserve(chunk)  # a full disk stops before the chunk's work
                    self.storage.write(chunk, self.collect_chunk(chunk))
                    bar.update(len(chunk))
                    self.write_card(time.time() - started, self.chunk_ends)
            return read_json(self.root / CARD, "dataset card")

    def collect_chunk(self, trajs: Sequence[int]) -> TensorDict:
        """Roll the trajectories ``trajs`` in parallel; rows [len(trajs), steps]."""
        n, steps = len(trajs), self.cfg.steps
        terms = {**copy.deepcopy(self.terms), **self.grid.term_values(trajs)}
        env_seed = self.cfg.seed * 1_000_003 + int(trajs[0])
        env = make_env(n, env_seed, self.env_cfg, {"terms": terms}, nthread=self.cfg.threads)
        env.append_transform(HistoryWindow(self.window, **self.feature_scales))
        torch.manual_seed(env_seed)
        collector = Collector(
            env,
            self.actor,
            frames_per_batch=n * min(self.cfg.batch_steps, steps),
            total_frames=n * steps,
            exploration_type=EXPLORATION[self.cfg.exploration],
            trust_policy=True,
            auto_register_policy_transforms=False,
        )
        parts, ends = [], []
        for batch in collector:
            parts.append(step_rows(batch, self.encoder))
            ends.append(torch.cat([batch[NEXT, TERMINATED], batch[NEXT, BLOWUP]], dim=-1))
        collector.shutdown()
        kept = torch.cat(ends, dim=1)[:, :steps].sum((0, 1))  # the steps stored, not the tail
        self.chunk_ends = {"falls": int(kept[0]), "blowups": int(kept[1])}  # the card adds them
        rows = torch.cat(parts, dim=1)[:, :steps]
        rows.set(TRAJ, torch.as_tensor(trajs, dtype=torch.int64)[:, None].expand(n, steps))
        return rows

    def write_card(self, seconds: float, ends: Mapping[str, int] | None = None) -> None:
        """Rewrite the card with the counts so far (``seconds`` and ``ends``, its falls and
        physics blow-ups, each of which reset that env: the chunk just written)."""
        progress = read_progress(self.root)
        done = progress["finished"]
        finished = set(done)
        counts = {
            s: {
                "trajectories": sum(k in finished for k in self.split[s]),
                "steps": sum(k in finished for k in self.split[s]) * self.cfg.steps,
            }
            for s in self.split
        }
        card = dict(self.card)
        old = self.root / CARD
        previous = read_json(old, "card") if old.is_file() else {}
        card["counts"] = {
            "trajectories_finished": len(done),
            "trajectories_planned": self.cfg.trajectories,
            "steps_finished": len(done) * self.cfg.steps,
            **counts,
        }
        card["commits"] = sorted(set(previous.get("commits", [])) | {git_commit()})
        card["collect_seconds"] = round(previous.get("collect_seconds", 0.0) + seconds, 2)
        card["episode_ends"] = _added_ends(previous, ends)
        card["progress_file"] = PROGRESS
        card["data_sha256"] = data_sha256(progress["sha256"]) if progress["sha256"] else None
        write_json(old, card)
