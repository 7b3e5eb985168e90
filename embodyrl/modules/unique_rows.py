"""Compute per-row work once per distinct row.

A PPO minibatch holds a few thousand samples but only as many distinct embodiments as there
were episodes in the batch (about one per env), and URMA's description encoder and mask head
depend on the description alone. ``UniqueRows`` groups equal rows, so that work runs on the
distinct rows and is gathered back. The grouping is exact: rows are keyed by a hash of their
bits, then checked element-wise; if two different rows ever share a key, every row is kept
(slower, still correct). Under ``torch.vmap`` (whose batching cannot produce data-dependent
shapes) and inside :func:`every_row` (the sync-free collection on a GPU, where a data-dependent
shape is a host read per step) every row is kept too.

Gradients: outputs and parameter gradients equal the ungrouped computation. A gradient with
respect to ``x`` itself arrives summed on one row of each group; that is exact for whatever
``x`` was computed from as long as equal rows come from equal inputs (URMA's latents of equal
descriptions), which is how the networks here use it.
"""

from __future__ import annotations

import contextlib

import torch
from torch._C._functorch import is_batchedtensor

_PROJECTIONS: dict[tuple[int, torch.device], torch.Tensor] = {}
_EVERY_ROW = [False]  # set inside every_row()


@contextlib.contextmanager
def every_row():
    """Within: ``UniqueRows`` keeps every row (the same results, no host read)."""
    before, _EVERY_ROW[0] = _EVERY_ROW[0], True
    try:
        yield
    finally:
        _EVERY_ROW[0] = before


def _projection(width: int, device: torch.device) -> torch.Tensor:
    """Fixed odd int64 multipliers per row width (own generator: the global RNG is untouched),
    kept on ``device`` (copied there once)."""
    if (width, device) not in _PROJECTIONS:
        gen = torch.Generator().manual_seed(width)
        weights = torch.randint(-(2**62), 2**62, (width,), dtype=torch.int64, generator=gen)
        _PROJECTIONS[width, device] = (weights | 1).to(device)
    return _PROJECTIONS[width, device]


def _row_keys(flat: torch.Tensor) -> torch.Tensor:
    """One int64 key per row from the rows' float32 bit patterns. Integer sums wrap and are
    exact, so equal rows get equal keys whatever the summation order."""
    bits = flat.detach().reshape(flat.shape[0], -1).float().view(torch.int32).long()
    return (bits * _projection(bits.shape[1], bits.device)).sum(-1)


class UniqueRows:
    """The distinct rows of ``x`` over its leading dims; a row is its last ``row_dims`` dims.

    ``rows`` holds the distinct rows ``[U, *row]``; ``expand(y)`` maps a per-distinct-row
    result ``[U, ...]`` back to ``[*leading, ...]``, so ``expand(rows)`` equals ``x``.
    """

    def __init__(self, x: torch.Tensor, row_dims: int) -> None:
        if not 1 <= row_dims <= x.dim():
            raise ValueError(f"row_dims={row_dims} must be in [1, {x.dim()}] for shape {x.shape}")
        split = x.dim() - row_dims
        self.leading = x.shape[:split]
        flat = x.reshape(-1, *x.shape[split:])
        self.inverse: torch.Tensor | None = None
        self.rows = flat
        if torch.compiler.is_exporting():  # torch.export: no data-dependent shapes either
            return
        if flat.shape[0] < 2 or is_batchedtensor(x) or _EVERY_ROW[0]:  # no data-dependent shape
            return
        _, inverse = torch.unique(_row_keys(flat), return_inverse=True)
        num_unique = int(inverse.max()) + 1
        if num_unique == flat.shape[0]:
            return
        first = torch.empty(num_unique, dtype=torch.long, device=flat.device)
        first.scatter_(0, inverse, torch.arange(flat.shape[0], device=flat.device))
        rows = flat[first]
        if torch.equal(rows[inverse], flat):  # a key collision (or NaN) keeps every row
            self.rows, self.inverse = rows, inverse

    @property
    def num_unique(self) -> int:
        return self.rows.shape[0]

    def expand(self, y: torch.Tensor) -> torch.Tensor:
        """``[U, ...] -> [*leading, ...]``: each original row gets its distinct row's result."""
        if self.inverse is not None:
            # index_select, not y[inverse]: its backward (index_add) is 2-7x faster on CPU
            # than advanced indexing's (index_put with accumulate).
            y = y.index_select(0, self.inverse)
        return y.reshape(*self.leading, *y.shape[1:])


def per_unique_row(fn, x: torch.Tensor, row_dims: int) -> torch.Tensor:
    """``fn(x)`` for a row-wise ``fn``, evaluated once per distinct row of ``x``."""
    unique = UniqueRows(x, row_dims)
    return unique.expand(fn(unique.rows))


__all__ = ["UniqueRows", "every_row", "per_unique_row"]
