"""Policy and value networks."""

from embodyrl.modules.layers import count_parameters, mlp, orthogonal_linear
from embodyrl.modules.urma import (
    ACTOR_CORE_IN_KEYS,
    BODY_DESCRIPTION_KEY,
    CRITIC_IN_KEYS,
    JOINT_DESCRIPTION_KEY,
    JOINT_LATENT_KEY,
    DescriptionEncoder,
    JointEncoder,
    URMAActorCore,
    URMAConfig,
    URMACritic,
    make_actor_core,
    make_description_encoder,
    make_latent_actor,
    make_urma_actor,
    make_urma_critic,
    split_actor,
)

__all__ = [
    "ACTOR_CORE_IN_KEYS",
    "BODY_DESCRIPTION_KEY",
    "CRITIC_IN_KEYS",
    "JOINT_DESCRIPTION_KEY",
    "JOINT_LATENT_KEY",
    "DescriptionEncoder",
    "JointEncoder",
    "URMAActorCore",
    "URMAConfig",
    "URMACritic",
    "count_parameters",
    "make_actor_core",
    "make_description_encoder",
    "make_latent_actor",
    "make_urma_actor",
    "make_urma_critic",
    "mlp",
    "orthogonal_linear",
    "split_actor",
]
