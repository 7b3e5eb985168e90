"""Policy and value networks, the embodiment adapters and the adaptive policy."""

from embodyrl.modules.adapters import AdapterConfig, adapter_state, load_adapter, make_adapter
from embodyrl.modules.adaptive_policy import load_adaptive_policy, make_adaptive_policy
from embodyrl.modules.layers import count_parameters, mlp, orthogonal_linear
from embodyrl.modules.loading import load_policy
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
    "AdapterConfig",
    "BODY_DESCRIPTION_KEY",
    "CRITIC_IN_KEYS",
    "JOINT_DESCRIPTION_KEY",
    "JOINT_LATENT_KEY",
    "DescriptionEncoder",
    "JointEncoder",
    "URMAActorCore",
    "URMAConfig",
    "URMACritic",
    "adapter_state",
    "count_parameters",
    "load_adapter",
    "load_adaptive_policy",
    "load_policy",
    "make_actor_core",
    "make_adaptive_policy",
    "make_adapter",
    "make_description_encoder",
    "make_latent_actor",
    "make_urma_actor",
    "make_urma_critic",
    "mlp",
    "orthogonal_linear",
    "split_actor",
]
