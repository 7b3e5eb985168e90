"""The embodiment randomisation's sync-free path: its per-step and per-reset updates as masked
device ops, for a ``Go2Env`` with ``sync_free`` on (docs/gpu.md).

Values are drawn for every env and kept where a bool mask [N] (the envs being reset, redrawn or
pushed) is set, so nothing is read to the host; the draws come from validated ranges and go
to the env through its unchecked ``*_where`` setters. Scheduled changes (an evaluation feature)
keep their host-side selection.
"""

from __future__ import annotations

import torch

from embodyrl.embodiment.terms import STATE_TERMS
from embodyrl.envs.sync_free import where_rows


class SyncFreeRandomization:
    """Masked forms of :class:`~embodyrl.embodiment.EmbodimentRandomization`'s updates."""

    def _keep_where(self, mask: torch.Tensor, values: dict[str, torch.Tensor]) -> None:
        """Term buffers take ``values`` (each [N, width]) where ``mask`` is set."""
        for name, value in values.items():
            setattr(self, name, where_rows(mask, value, getattr(self, name)))

    def _write_where(self, env, mask: torch.Tensor) -> None:
        if self._fields:
            fields = self.embodiment_fields(env.env_ids())
            env.write_embodiment_where(mask, {k: v for k, v in fields.items() if k in self._fields})

    def _begin_episodes_where(self, env, mask: torch.Tensor) -> None:
        """New episodes in the envs of ``mask``: levels, draws, bodies and start poses."""
        every = env.env_ids()
        if self.curriculum is not None:
            self._update_levels_where(env, mask)
            scale = self.curriculum.penalty_scale(self.curriculum_level[:, 0])
            env.set_penalty_scale_where(mask, scale)
        self._keep_where(
            mask, self.sampler.sample_all(every, self.curriculum_level, self._rng, STATE_TERMS)
        )
        self._write_where(env, mask)
        if self._init_pose:
            pose = torch.cat([self.init_roll_pitch, self.init_yaw], -1)
            env.set_start_pose_where(mask, pose)
        self._keep_where(mask, {n: torch.zeros_like(getattr(self, n)) for n in self._stats})

    def _update_levels_where(self, env, mask: torch.Tensor) -> None:
        """Move the levels of the envs of ``mask`` that end an episode (not a first reset)."""
        steps = self.episode_steps
        ended = mask & (steps > 0)
        per_step = steps.clamp(min=1)
        error = self.episode_error / per_step
        yaw = self.episode_yaw_error / per_step if "episode_yaw_error" in self._stats else None
        success = self.curriculum.success(steps, error, env.cfg.episode_length, yaw)
        new = self.curriculum.update(self.curriculum_level, success)
        self.curriculum_level = where_rows(ended, new, self.curriculum_level)
        counts = torch.stack([ended.sum(), (ended & success).sum()])
        self.__dict__["_episode_counts"] = self._episode_counts.to(counts.device) + counts

    def _step_updates_where(self, env, n: int) -> None:
        """Mid-episode redraws and random pushes of this step, masked."""
        on = {"generator": self._rng, "device": self._rng.device}
        every = env.env_ids()
        if self.mid_episode_prob > 0.0:
            redraw = torch.rand(n, **on) < self.mid_episode_prob
            draws = self.sampler.sample_all(
                every, self.curriculum_level, self._rng, self.mid_episode_terms
            )
            self._keep_where(redraw, draws)
            self._write_where(env, redraw)
        term = self.terms["push"]
        if term.enabled:
            kick = torch.rand(n, **on) < float(env.dt) / term.interval_s
            v = self.sampler.sample("push", every, self.curriculum_level, self._rng)
            env.push_where(kick, torch.cat([v, torch.zeros_like(v[:, :1])], -1))


__all__ = ["SyncFreeRandomization"]
