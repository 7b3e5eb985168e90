"""The TensorDict keys every part of embodyrl agrees on (one home; see docs/interfaces.md).

Env, transforms, policy modules, training and evaluation import these names instead of
spelling the strings, so a key is renamed in one place. This module imports nothing.
"""

from __future__ import annotations

# ---------------------------------------------------------------- env observation
EMBODIMENT = "embodiment"
"""Sub-tensordict of everything known about the body: descriptions, latents, term values."""

JOINT_DESCRIPTION = (EMBODIMENT, "joint_description")
"""Normalised per-joint description [N, J, D_joint]."""

BODY_DESCRIPTION = (EMBODIMENT, "body_description")
"""Normalised body description [N, D_body]."""

JOINT_LATENT = (EMBODIMENT, "joint_latent")
"""Per-joint description latent [N, J, L], written by E_lat or by an adapter."""

CURRICULUM_LEVEL = (EMBODIMENT, "curriculum_level")
"""Curriculum level of each env in [0, 1] [N, 1] (with EmbodimentRandomization)."""

JOINT_STATE = "joint_state"
"""Per-joint proprioception [N, J, 3]: scaled position offset, scaled velocity, last action."""

BODY_STATE = "body_state"
"""Trunk proprioception and command [N, 9]: scaled angular velocity, scaled command, gravity."""

PRIVILEGED = "privileged"
"""Critic-only truth [N, 8]: scaled body-frame linear velocity, height, foot contacts."""

COMMAND = "command"
"""Raw velocity command (vx, vy, yaw rate) [N, 3]."""

FOOT_CONTACT = "foot_contact"
"""Bool foot-floor contact per leg [N, 4]."""

STEP_COUNT = "step_count"
"""Steps taken in the current episode [N, 1] (long)."""

BLOWUP = "blowup"
"""Bool [N, 1]: the env's physics blew up this step and it was reset."""

REWARD_TERMS = "reward_terms"
"""Sub-tensordict of each active reward term, weighted as in the total [N, 1]."""

# ------------------------------------------------------------------ env step I/O
ACTION = "action"
"""Joint targets relative to the nominal pose, in units of the action scale [N, J]."""

REWARD = "reward"
EPISODE_REWARD = "episode_reward"
"""Running return of the current episode [N, 1] (TorchRL ``RewardSum``'s output)."""
DONE = "done"
TERMINATED = "terminated"
TRUNCATED = "truncated"
RESET = "_reset"
NEXT = "next"

# -------------------------------------------------------------------- policy outputs
LOC = "loc"
SCALE = "scale"
ACTION_LOG_PROB = "action_log_prob"
STATE_VALUE = "state_value"

# ------------------------------------------------------------------ adaptation
HISTORY = "history"
"""Per-joint feature window [N, J, T, 8], oldest step first (``HistoryWindow``'s output)."""

HISTORY_MASK = "history_mask"
"""[N, T] bool: True where the window's step belongs to the current episode."""

ESTIMATE = "estimate"
"""Sub-tensordict of what an adapter estimates about the body (never the env's truth)."""

EST_JOINT_PARAMS = (ESTIMATE, "joint_params")
"""Explicit adapter: per-joint adaptable parameters [N, J, 4] (ADAPTABLE_COLUMNS order)."""

EST_JOINT_LATENT = (ESTIMATE, "joint_latent")
"""Latent adapter: per-joint latent [N, J, L] (or E_lat of the explicit estimate)."""

EST_BODY_DESCRIPTION = (ESTIMATE, "body_description")
"""Both adapters: body description (trunk-mass offset / MASS_SCALE) [N, 1]."""

EST_JOINT_DESCRIPTION = (ESTIMATE, "joint_description")
"""Explicit adaptive policy: the full joint description it feeds E_lat [N, J, 13]."""

FED_BODY_DESCRIPTION = (ESTIMATE, "body_description_fed")
"""Adaptive policy with ``body="nominal"``: the canonical Go2's body description it feeds the
frozen policy in place of the estimate [N, 1] (the estimate stays under its own key)."""

IMPLICIT = "implicit"
"""Sub-tensordict of the implicit policy's intermediates (no estimate, no description)."""

IMPLICIT_JOINT_LATENT = (IMPLICIT, "joint_latent")
"""Implicit policy: per-joint latent from the history window [N, J, L]."""

IMPLICIT_BODY_DESCRIPTION = (IMPLICIT, "body_description")
"""Implicit policy: the canonical Go2's body description it feeds its decoder [N, 1]."""


def reward_term(name: str) -> tuple[str, str]:
    """Key of one reward term, e.g. ``reward_term("tracking_xy")``."""
    return (REWARD_TERMS, name)


def embodiment_term(name: str) -> tuple[str, str]:
    """Key of one randomisation term's value, e.g. ``embodiment_term("trunk_mass_offset")``."""
    return (EMBODIMENT, name)
