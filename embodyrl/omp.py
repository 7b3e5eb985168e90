"""OpenMP's wait policy for torch's threads: sleep between parallel regions, never spin.

torch's OpenMP threads (libgomp) spin for a while after every parallel region by default. Next
to MuJoCo's rollout threads, or on a machine something else also uses, the spinning threads
take the cores the work needs: on the 2-core machine here, with another process busy, a PPO
iteration at the recipe defaults took collect 13 s + learn 30 s with 2 torch threads against
4-5 s + 7 s with 1 thread, and 4-5 s + 7 s with 2 threads once they slept instead
(``OMP_WAIT_POLICY=PASSIVE``; ``benchmarks/omp_wait_policy.py`` measures both policies in one
run). libgomp reads the variable once, when torch loads it, so ``import embodyrl`` sets it only
where it is unset and torch is not imported yet; a value you set is kept.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Container, MutableMapping

#: The policy ``import embodyrl`` chooses where none is set.
DEFAULT_WAIT_POLICY = "PASSIVE"


def choose_wait_policy(
    environ: MutableMapping[str, str] | None = None, modules: Container[str] | None = None
) -> str | None:
    """Set ``OMP_WAIT_POLICY`` to :data:`DEFAULT_WAIT_POLICY` and return it, or return None
    where it is set already or torch is already imported (too late to take effect)."""
    environ = os.environ if environ is None else environ
    modules = sys.modules if modules is None else modules
    if "OMP_WAIT_POLICY" in environ or "torch" in modules:
        return None
    environ["OMP_WAIT_POLICY"] = DEFAULT_WAIT_POLICY
    return DEFAULT_WAIT_POLICY
