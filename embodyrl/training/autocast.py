"""Run a TensorDict module under CPU bfloat16 autocast (AMX makes bf16 matmuls much faster)."""

from __future__ import annotations

import contextlib

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from embodyrl.modules.unique_rows import every_row


class Autocast(TensorDictModuleBase):
    """Wraps ``module`` so its forward runs under ``torch.autocast(device, dtype)``.

    Parameters stay float32 (they are the wrapped module's own); only the matmuls run in
    bfloat16. URMA casts its outputs back to float32, so distributions stay float32.
    ``every_row``: run it inside :func:`~embodyrl.modules.unique_rows.every_row` too (the
    sync-free collection: no data-dependent shapes, so no host read per step).
    """

    def __init__(
        self,
        module: TensorDictModuleBase,
        enabled: bool = True,
        device_type: str = "cpu",
        every_row: bool = False,
    ) -> None:
        super().__init__()
        self.module = module
        self.enabled = enabled
        self.device_type = device_type
        self.every_row = every_row
        self.in_keys = module.in_keys
        self.out_keys = module.out_keys

    def forward(self, tensordict: TensorDictBase, *args, **kwargs) -> TensorDictBase:
        rows = every_row() if self.every_row else contextlib.nullcontext()
        with rows, torch.autocast(self.device_type, dtype=torch.bfloat16, enabled=self.enabled):
            return self.module(tensordict, *args, **kwargs)


def cpu_has_fast_bf16() -> bool:
    """True when the CPU has bfloat16 matrix units (AMX or AVX512-BF16).

    Without them (e.g. AVX2-only CPUs) autocast to bfloat16 is several times *slower* than
    float32, so ``"auto"`` settings resolve through this check.
    """
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            flags = f.read()
    except OSError:
        return False
    return "amx_bf16" in flags or "avx512_bf16" in flags


def resolve_bf16(setting: bool | str) -> bool:
    """``True``/``False`` as given; ``"auto"`` -> :func:`cpu_has_fast_bf16`."""
    if setting == "auto":
        return cpu_has_fast_bf16()
    if isinstance(setting, bool):
        return setting
    raise ValueError(f"bf16 setting must be true, false or 'auto', got {setting!r}")
