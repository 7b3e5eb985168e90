"""torch's thread count during evaluation, set against the simulator's threads.

An evaluation alternates simulator steps (MuJoCo's rollout threads, one per core by default)
and policy calls on a few hundred envs at most. torch's default of one intra-op thread per
core then only adds OpenMP threads that spin on cores the simulator (or another process)
holds: at 100 envs one policy call took 215 ms with the default threads against 9.5 ms with
one thread on a loaded 2-core machine (docs/findings.md has the CPU-speed measurements). So
evaluation runs torch on :data:`EVAL_TORCH_THREADS` thread(s) and gives the caller's setting
back afterwards.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

EVAL_TORCH_THREADS = 1


@contextmanager
def torch_threads(n: int | None = EVAL_TORCH_THREADS) -> Iterator[int]:
    """Run the block with ``torch.set_num_threads(n)`` (None: leave it), then restore it."""
    before = torch.get_num_threads()
    if n is not None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"torch_threads={n!r} must be an integer >= 1 or null")
        torch.set_num_threads(n)
    try:
        yield torch.get_num_threads()
    finally:
        torch.set_num_threads(before)


__all__ = ["EVAL_TORCH_THREADS", "torch_threads"]
