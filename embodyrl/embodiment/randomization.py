"""``EmbodimentRandomization``: per-env embodiment draws, curriculum and changes, as a TorchRL
transform over :class:`~embodyrl.envs.Go2Env`.

Hooks (TorchRL's ``TransformedEnv``): before the base env resets, the envs being reset get a
new embodiment (in physics and in the description, so the reset observation shows it);
before each base step, scheduled changes, mid-episode redraws and pushes are applied (so they
act in that step and its observation shows them); after reset and step the sampled values
and curriculum levels are written under ``("embodiment", <term>)``.

State (levels, sampled values, episode statistics) lives in registered buffers and the
generator state in ``get_extra_state``, so ``state_dict()`` saves all of it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import Transform

from embodyrl import keys
from embodyrl.embodiment.curriculum import Curriculum
from embodyrl.embodiment.sampler import TermSampler
from embodyrl.embodiment.schedule import PHYSICAL_TERMS, ChangeSchedule, EmbodimentChange
from embodyrl.embodiment.sync_free import SyncFreeRandomization
from embodyrl.embodiment.terms import (
    EMBODIMENT_TERMS,
    STATE_TERMS,
    TERM_FIELDS,
    TERM_WIDTH,
    check_name,
    fields_from_terms,
    fixed_tensor,
    make_terms,
)
from embodyrl.envs.body import check_field

LEVEL = keys.CURRICULUM_LEVEL[1]
#: The Go2Env methods this transform calls (an env offering them all may stand in for one).
ENV_METHODS = (
    "env_ids",
    "set_embodiment",
    "push",
    "set_start_pose",
    "set_penalty_scale",
    "step_counter",
    "physics_state",
)
_STATS = ("episode_steps", "episode_error")


def _as_curriculum(value: Curriculum | Mapping | bool | None) -> Curriculum | None:
    if value is None or value is False:
        return None
    if value is True:
        return Curriculum()
    if isinstance(value, Mapping):
        return Curriculum(**value)
    if not isinstance(value, Curriculum):
        raise TypeError(f"curriculum must be a Curriculum, a mapping or a bool, got {value!r}")
    return value


class EmbodimentRandomization(SyncFreeRandomization, Transform):
    """Samples each env's embodiment at its resets (and mid-episode when asked).

    Args:
        terms: overrides of the default terms (the paper's final ranges), by name: a
            :class:`~embodyrl.embodiment.terms.Term`, a mapping of its fields, ``False`` to
            switch it off, or a value to fix it (see :func:`make_terms`);
            :func:`fixed_embodiment` builds a fully fixed set.
        curriculum: a :class:`Curriculum` (or its fields, or True for the default) to grow
            the ranges per env; None draws from the full ranges and leaves penalties alone.
        schedule: abrupt changes (:class:`ChangeSchedule` or a list of
            :class:`EmbodimentChange` / their argument mappings).
        mid_episode_prob: per env and step, the probability of redrawing
            ``mid_episode_terms`` during the episode.
        mid_episode_terms: the terms such a redraw samples.
        seed: seed of the transform's own generator (None: drawn from torch's global one).
    """

    def __init__(
        self,
        terms: Mapping[str, Any] | None = None,
        *,
        curriculum: Curriculum | Mapping[str, Any] | bool | None = None,
        schedule: ChangeSchedule | Iterable[EmbodimentChange | Mapping[str, Any]] | None = None,
        mid_episode_prob: float = 0.0,
        mid_episode_terms: Sequence[str] = EMBODIMENT_TERMS,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        self.terms = make_terms(terms)
        self.sampler = TermSampler(self.terms)
        self.curriculum = _as_curriculum(curriculum)
        self.schedule = (
            schedule if isinstance(schedule, ChangeSchedule) else ChangeSchedule(schedule or ())
        )
        if not 0.0 <= float(mid_episode_prob) <= 1.0:
            raise ValueError(f"mid_episode_prob {mid_episode_prob} lies outside [0, 1]")
        for name in mid_episode_terms:
            check_name(name, PHYSICAL_TERMS)
        self.mid_episode_prob = float(mid_episode_prob)
        self.mid_episode_terms = tuple(mid_episode_terms)
        on = {k for k, t in self.terms.items() if t.enabled}
        touched = on | self.schedule.terms() | set(self.mid_episode_terms)
        self._fields = {f for k in touched for f in TERM_FIELDS[k]}
        self._init_pose = bool(on & {"init_roll_pitch", "init_yaw"})
        self.seed = int(torch.randint(0, 2**31 - 1, ()).item()) if seed is None else int(seed)
        self._rng = torch.Generator().manual_seed(self.seed)
        for name in STATE_TERMS:
            self.register_buffer(name, torch.zeros(0, TERM_WIDTH[name]))
        self.register_buffer(LEVEL, torch.zeros(0, 1))
        self.register_buffer("episode_steps", torch.zeros(0, dtype=torch.long))
        self.register_buffer("episode_error", torch.zeros(0))
        # Yaw-rate error sums only when the curriculum judges them (default state unchanged).
        self._stats = _STATS
        if self.curriculum is not None and self.curriculum.max_yaw_error is not None:
            self._stats = (*_STATS, "episode_yaw_error")
            self.register_buffer("episode_yaw_error", torch.zeros(0))
        self.__dict__["_checked"] = None  # batch size the per-env settings were checked for
        self.__dict__["_stale"] = False  # physics lags the buffers (after load_state_dict)
        self.__dict__["_episodes"] = [0, 0]  # ended episodes, successes since metrics()
        self.__dict__["_episode_counts"] = torch.zeros(2, dtype=torch.long)  # ... sync-free

    # ------------------------------------------------------------------ binding
    def _base_env(self):
        """The Go2Env under the container (None when the transform is not in an env)."""
        env = self.container
        if env is None:
            return None
        while hasattr(env, "base_env"):
            env = env.base_env
        missing = [a for a in ENV_METHODS if not callable(getattr(env, a, None))]
        if missing or len(env.batch_size) != 1:
            raise TypeError(
                f"EmbodimentRandomization needs a Go2Env-like base env with batch [N] and the "
                f"methods {list(ENV_METHODS)}; {type(env).__name__} lacks "
                f"{missing or 'a 1-D batch'}"
            )
        self._bind(env)
        return env

    def _bind(self, env) -> None:
        n = int(env.batch_size[0])
        if self._checked == n:
            if self._stale:
                self.__dict__["_stale"] = False
                self._write(env, env.env_ids())
            return
        if self.curriculum_level.shape[0] == 0:
            self._allocate(n)
        elif self.curriculum_level.shape[0] != n:
            raise ValueError(
                f"EmbodimentRandomization holds state for {self.curriculum_level.shape[0]} envs, "
                f"but the env has {n}"
            )
        self._to_device(env.device)
        for name, rows in self.sampler.fixed_rows().items():
            if rows != n:
                raise ValueError(f"term {name!r}: fixed value has {rows} rows for {n} envs")
        for change in self.schedule:
            change.check(n)
        self.__dict__["_checked"] = n
        self._bind(env)

    def _to_device(self, device: torch.device) -> None:
        """Keep the state, the sampler's values and the generator on the env's ``device``."""
        for name in (*STATE_TERMS, LEVEL, *self._stats):
            setattr(self, name, getattr(self, name).to(device))
        self.sampler.to(device)
        if self._rng.device != torch.device(device):
            self._rng = torch.Generator(device=device).manual_seed(self.seed)

    def _allocate(self, n: int) -> None:
        for name in STATE_TERMS:
            setattr(self, name, self.sampler.nominal(name, n))
        start = 1.0 if self.curriculum is None else self.curriculum.initial_level
        setattr(self, LEVEL, torch.full((n, 1), float(start)))
        self.episode_steps = torch.zeros(n, dtype=torch.long)
        for name in self._stats[1:]:
            setattr(self, name, torch.zeros(n))

    # ---------------------------------------------------------------- embodiment
    def embodiment_fields(
        self, ids: torch.Tensor, overrides: Mapping[str, torch.Tensor] | None = None
    ) -> dict[str, torch.Tensor]:
        """Embodiment fields of envs ``ids`` implied by their current term values (with
        ``overrides`` [k, width] in place of some)."""
        values = {name: getattr(self, name)[ids] for name in STATE_TERMS}
        values.update(overrides or {})
        return fields_from_terms(values)

    def _write(self, env, ids: torch.Tensor) -> None:
        if len(ids) and self._fields:
            fields = self.embodiment_fields(ids)
            env.set_embodiment(ids, **{k: v for k, v in fields.items() if k in self._fields})

    def set_values(self, env_ids: Any = None, **values: Any) -> None:
        """Set term values of ``env_ids`` (indices or a bool mask; None: all) now, e.g.
        between steps of an evaluation; they act from the next step on and last until those
        envs reset. Everything is validated before anything is written."""
        env = self._require_env()
        ids = env.env_ids(env_ids)
        new: dict[str, torch.Tensor] = {}
        for name, value in values.items():
            check_name(name, PHYSICAL_TERMS)
            v = fixed_tensor(name, value)
            if v.shape[0] not in (1, len(ids)):
                raise ValueError(
                    f"term {name!r}: {v.shape[0]} rows of values for {len(ids)} env ids"
                )
            new[name] = v.expand(len(ids), v.shape[-1]).clone()
        fields = self.embodiment_fields(ids, new)
        touched = {f for name in new for f in TERM_FIELDS[name]}
        for field in sorted(touched):
            check_field(field, fields[field])  # combined values (e.g. offset and scale)
        for name, value in new.items():
            getattr(self, name)[ids] = value
        self._fields |= touched
        self._write(env, ids)

    def _require_env(self):
        env = self._base_env()
        if env is None:
            raise RuntimeError("EmbodimentRandomization is not inside a TransformedEnv")
        return env

    # --------------------------------------------------------------------- reset
    def _reset_env_preprocess(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        env = self._base_env()
        if env is None:
            return tensordict
        n = int(env.batch_size[0])
        mask = None if tensordict is None else tensordict.get(keys.RESET, None)
        if getattr(env, "sync_free", False):
            every = torch.ones(n, dtype=torch.bool, device=env.device)
            self._begin_episodes_where(env, every if mask is None else mask.reshape(n, -1).any(-1))
            return tensordict
        ids = env.env_ids() if mask is None else mask.reshape(n, -1).any(-1).nonzero()[:, 0]
        if len(ids):
            self._begin_episodes(env, ids)
        return tensordict

    def _begin_episodes(self, env, ids: torch.Tensor) -> None:
        if self.curriculum is not None:
            self._update_levels(env, ids)
            env.set_penalty_scale(ids, self.curriculum.penalty_scale(self.curriculum_level[ids, 0]))
        draws = self.sampler.sample_all(ids, self.curriculum_level[ids], self._rng, STATE_TERMS)
        for name, value in draws.items():
            getattr(self, name)[ids] = value
        self._write(env, ids)
        if self._init_pose:
            env.set_start_pose(ids, torch.cat([self.init_roll_pitch[ids], self.init_yaw[ids]], -1))
        self.episode_steps[ids] = 0
        for name in self._stats[1:]:
            getattr(self, name)[ids] = 0.0

    def _update_levels(self, env, ids: torch.Tensor) -> None:
        steps = self.episode_steps[ids]
        ids, steps = ids[steps > 0], steps[steps > 0]  # the first reset ends no episode
        if not len(ids):
            return
        error = self.episode_error[ids] / steps
        yaw = self.episode_yaw_error[ids] / steps if "episode_yaw_error" in self._stats else None
        success = self.curriculum.success(steps, error, env.cfg.episode_length, yaw)
        self.curriculum_level[ids] = self.curriculum.update(self.curriculum_level[ids], success)
        self._episodes[0] += len(ids)
        self._episodes[1] += int(success.sum())

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._write_state(tensordict_reset)

    # ---------------------------------------------------------------------- step
    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        env = self._base_env()
        if env is None:
            return tensordict
        n = int(env.batch_size[0])
        sync_free = getattr(env, "sync_free", False)
        changed = torch.zeros(n, dtype=torch.bool, device=env.device)
        if sync_free:
            self._step_updates_where(env, n)
        elif self.mid_episode_prob > 0.0:
            redraw = torch.rand(n, generator=self._rng, device=env.device) < self.mid_episode_prob
            ids = redraw.nonzero()[:, 0]
            if len(ids):
                level = self.curriculum_level[ids]
                for name, value in self.sampler.sample_all(
                    ids, level, self._rng, self.mid_episode_terms
                ).items():
                    getattr(self, name)[ids] = value
                changed |= redraw
        for change in self.schedule:
            ids, rows = change.due(env.step_counter())
            if not len(ids):
                continue
            for name in change.values:
                value = change.value(name, rows)
                if name == "push":
                    env.push(ids, torch.cat([value, torch.zeros(len(ids), 1)], -1))
                else:
                    getattr(self, name)[ids] = value
                    changed[ids] = True
        if len(self.schedule) or not sync_free:  # scheduled changes: selected on the host
            self._write(env, changed.nonzero()[:, 0])
        if not sync_free:
            self._random_pushes(env, n)
        return tensordict

    def _random_pushes(self, env, n: int) -> None:
        term = self.terms["push"]
        if not term.enabled:
            return
        draw = torch.rand(n, generator=self._rng, device=env.device)
        kick = draw < float(env.dt) / term.interval_s
        ids = kick.nonzero()[:, 0]
        if len(ids):
            v = self.sampler.sample("push", ids, self.curriculum_level[ids], self._rng)
            env.push(ids, torch.cat([v, torch.zeros_like(v[:, :1])], -1))

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        env = self._require_env()
        command = tensordict.get(keys.COMMAND, None)
        if command is None:
            command = next_tensordict.get(keys.COMMAND)
        physics = env.physics_state()
        velocity = physics["base_lin_vel_body"][..., :2]
        self.episode_error += (command[..., :2] - velocity).norm(dim=-1).to(torch.float32)
        if "episode_yaw_error" in self._stats:
            yaw_rate = physics["base_ang_vel"][..., 2]
            self.episode_yaw_error += (command[..., 2] - yaw_rate).abs().to(torch.float32)
        self.episode_steps += 1
        return self._write_state(next_tensordict)

    def _write_state(self, tensordict: TensorDictBase) -> TensorDictBase:
        for name in (*STATE_TERMS, LEVEL):
            tensordict.set(keys.embodiment_term(name), getattr(self, name).clone())
        return tensordict

    # --------------------------------------------------------------------- specs
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = observation_spec.shape, observation_spec.device
        if keys.EMBODIMENT not in observation_spec:
            observation_spec[keys.EMBODIMENT] = Composite(shape=shape, device=device)
        sub = observation_spec[keys.EMBODIMENT]
        for name in STATE_TERMS:
            cls = Bounded if name == "joint_limit_scale" else Unbounded
            kw = {"low": 0.0, "high": 1.0} if cls is Bounded else {}
            sub[name] = cls(
                shape=(*shape, TERM_WIDTH[name]), dtype=torch.float32, device=device, **kw
            )
        sub[LEVEL] = Bounded(0.0, 1.0, shape=(*shape, 1), dtype=torch.float32, device=device)
        return observation_spec

    # ------------------------------------------------------- seeding and checkpoints
    def set_seed(self, seed: int) -> None:
        """Reseed the transform's generator."""
        self.seed = int(seed)
        self._rng.manual_seed(self.seed)

    def get_extra_state(self) -> dict[str, Any]:
        return {"rng": self._rng.get_state(), "seed": self.seed}

    def set_extra_state(self, state: dict[str, Any]) -> None:
        self._rng.set_state(torch.as_tensor(state["rng"], dtype=torch.uint8))
        self.seed = int(state["seed"])

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs) -> None:
        yaw, err = prefix + "episode_yaw_error", state_dict.get(prefix + "episode_error")
        if "episode_yaw_error" in self._stats and yaw not in state_dict and err is not None:
            state_dict[yaw] = torch.zeros_like(err)  # a checkpoint from before the yaw bound
        for name in (*STATE_TERMS, LEVEL, *self._stats):
            value = state_dict.get(prefix + name)
            if value is not None and value.shape != getattr(self, name).shape:
                setattr(self, name, torch.empty_like(value))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
        self.__dict__["_checked"] = None
        self.__dict__["_stale"] = True

    # ------------------------------------------------------------------- logging
    def metrics(self) -> dict[str, float]:
        """Curriculum level statistics and the success rate of episodes ended since the
        last call (for the run logger)."""
        out: dict[str, float] = {}
        if self.curriculum_level.numel():
            level = self.curriculum_level
            out.update(
                {
                    "curriculum/level_mean": level.mean().item(),
                    "curriculum/level_min": level.min().item(),
                    "curriculum/level_max": level.max().item(),
                }
            )
        ended, won = self._episodes
        counts = self._episode_counts.tolist()  # the sync-free path's (one read per call)
        ended, won = ended + counts[0], won + counts[1]
        self.__dict__["_episode_counts"] = torch.zeros_like(self._episode_counts)
        if ended:
            out["curriculum/success_rate"] = won / ended
            out["curriculum/episodes"] = float(ended)
        self.__dict__["_episodes"] = [0, 0]
        return out

    def __repr__(self) -> str:
        on = [k for k, t in self.terms.items() if t.enabled]
        return (
            f"{type(self).__name__}(terms={on}, curriculum={self.curriculum is not None}, "
            f"changes={len(self.schedule)}, seed={self.seed})"
        )


__all__ = ["EmbodimentRandomization"]
