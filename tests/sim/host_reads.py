"""``HostReads``: counts the torch calls that would copy to or from the host, or wait for the
device, if the tensors lived on a GPU.

Run on the CPU (Warp's CPU device shares host memory), nothing is copied; what is counted is
whether code makes calls that on CUDA copy or synchronise: reads to the host (``.cpu()``,
``.numpy()``, ``.item()``, ``.tolist()``, ``bool()``/``int()``/``float()`` of a tensor),
ops whose output shape depends on the data (``nonzero``, ``unique``, bool-mask indexing and
``masked_select``: CUDA must tell the host the shape), and copies between devices or from host
data (``.to`` another device, ``.cuda()``, ``torch.tensor``/``as_tensor``/``from_numpy``). A
``.to`` between devices cannot happen on a CPU-only machine; there, tensors made from host
data stand for what would be copied to the GPU.
"""

from __future__ import annotations

from collections import Counter

import torch
from torch.overrides import TorchFunctionMode

READS = ("cpu", "numpy", "item", "tolist", "__bool__", "__int__", "__float__", "__index__")
SHAPE_FROM_DATA = (
    "nonzero",
    "argwhere",
    "unique",
    "_unique2",
    "unique_consecutive",
    "masked_select",
)
TRANSFERS = ("cuda", "tensor", "as_tensor", "from_numpy", "pin_memory")


def _bool_index(args) -> bool:
    index = args[1] if len(args) > 1 else None
    parts = index if isinstance(index, tuple) else (index,)
    return any(isinstance(p, torch.Tensor) and p.dtype == torch.bool for p in parts)


def _to_device(args, kwargs) -> bool:
    """``Tensor.to`` onto another device than the tensor's (a same-device ``.to`` is free)."""
    for target in (*args[1:], kwargs.get("device")):
        if isinstance(target, torch.Tensor):
            target = target.device
        if isinstance(target, str | torch.device):
            return torch.device(target) != args[0].device
    return False


class HostReads(TorchFunctionMode):
    """``calls``: a Counter of the counted call names (``"bool_index"``, ``"to_device"`` for
    those two) made while the mode is active."""

    NAMES = READS + SHAPE_FROM_DATA + TRANSFERS

    def __init__(self) -> None:
        super().__init__()
        self.calls: Counter[str] = Counter()

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        name = getattr(func, "__name__", "")
        if name in self.NAMES:
            self.calls[name] += 1
        elif name == "__getitem__" and _bool_index(args):
            self.calls["bool_index"] += 1
        elif name == "to" and _to_device(args, kwargs):
            self.calls["to_device"] += 1
        return func(*args, **kwargs)


__all__ = ["HostReads"]
