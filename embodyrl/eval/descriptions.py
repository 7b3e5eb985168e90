"""Description probes: run a policy on the true description, the canonical Go2's, or another
condition's (``description=true|nominal|adaptable|<condition>``).

``true`` is the paper's *Oracle* (the env's own description); ``nominal`` its *No Adaptation*
baseline (the base policy told it is the intact Go2); ``adaptable`` the truth in the columns an
explicit adapter estimates and the canonical Go2's in the rest (PD gains, structure): the
Oracle an explicit adapter can reach; a condition name gives every trial that condition's
description (its embodiment on the nominal robot, without the band's draws). An implicit
policy reads no description: it has one row, ``implicit`` (:func:`policy_descriptions`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tensordict.nn import TensorDictModuleBase, TensorDictSequential

from embodyrl.eval.rollout import base_go2
from embodyrl.modules.description_source import (
    adaptable_truth_source,
    description_source_of,
    nominal_description_source,
)
from embodyrl.modules.implicit import is_implicit
from embodyrl.tasks.condition_env import make_condition_env
from embodyrl.tasks.conditions import resolve_conditions

TRUE, NOMINAL, ADAPTABLE = "true", "nominal", "adaptable"
ADAPTIVE = "adaptive"
"""The adaptive policy's row (:mod:`embodyrl.eval.estimates`): its own estimate, no source."""
IMPLICIT = "implicit"
"""An implicit policy's only row: it reads its history window and no description."""
LABELS = {
    TRUE: "Oracle",
    NOMINAL: "No Adaptation",
    ADAPTABLE: "Oracle (adapter's columns)",
    ADAPTIVE: "Adaptive",
    IMPLICIT: "Implicit",
}


def description_name(value: Any) -> str:
    """``true`` (also YAML's boolean true), ``nominal`` or a condition name, as a string."""
    if value is True:
        return TRUE
    if not isinstance(value, str) or not value:
        raise ValueError(f"description={value!r}: use true, nominal, adaptable or a condition name")
    return value


def probe_policy(
    policy: TensorDictModuleBase, description: Any, env_cfg: Mapping[str, Any] | None = None
) -> TensorDictModuleBase:
    """``policy`` fed the chosen description (see the module docstring)."""
    name = description_name(description)
    if name in (TRUE, IMPLICIT):
        return policy
    if name == NOMINAL:
        source = nominal_description_source()
    elif name == ADAPTABLE:
        source = adaptable_truth_source()
    else:
        try:
            condition = resolve_conditions([name])[0]
        except ValueError as e:
            raise ValueError(
                f"description={name!r}: not true, nominal, adaptable or a condition ({e})"
            ) from None
        env = make_condition_env(condition, 1, seed=0, env_cfg=env_cfg, band=None, nthread=1)
        env.reset()
        source = description_source_of(base_go2(env))
        env.close()
    return TensorDictSequential(source, policy)


def policy_descriptions(
    policy: TensorDictModuleBase, descriptions: list[str], given: bool
) -> list[str]:
    """The rows ``policy`` is evaluated on. An implicit policy reads no description, so it has
    one row, ``implicit`` (its default; ``given``, the user's ``descriptions`` must be exactly
    that); a policy that reads one may not ask for the ``implicit`` row."""
    if not is_implicit(policy):
        if IMPLICIT in descriptions:
            raise ValueError(
                f"descriptions={descriptions}: {IMPLICIT!r} is an implicit policy's row, and this "
                "policy reads a description: use true, nominal, adaptable or a condition name"
            )
        return descriptions
    if given and descriptions != [IMPLICIT]:
        raise ValueError(
            f"descriptions={descriptions}: an implicit policy reads no description, so it has "
            f"one row: descriptions=[{IMPLICIT}] (the default for it)"
        )
    return [IMPLICIT]


__all__ = [
    "ADAPTABLE",
    "ADAPTIVE",
    "IMPLICIT",
    "LABELS",
    "NOMINAL",
    "TRUE",
    "description_name",
    "policy_descriptions",
    "probe_policy",
]
