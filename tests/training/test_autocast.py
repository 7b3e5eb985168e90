"""bf16 settings ("auto" follows the CPU's bf16 units) and the Autocast module wrapper."""

from __future__ import annotations

import io
import re

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from embodyrl.training import autocast as autocast_mod
from embodyrl.training.autocast import Autocast, cpu_has_fast_bf16, resolve_bf16

CPUINFO = "processor\t: 0\nmodel name\t: scripted\nflags\t\t: fpu sse2 avx2 {}\n\n"


@pytest.mark.parametrize(
    ("flags", "fast"),
    [
        ("avx512f avx512_vnni", False),  # AVX-512 without its bf16 instructions
        ("amx_tile amx_int8", False),  # AMX without the bf16 unit
        ("avx512f avx512_bf16", True),
        ("amx_bf16 amx_tile", True),
    ],
)
def test_auto_follows_the_cpuinfo_flags(monkeypatch, flags, fast):
    def scripted(path, *args, **kwargs):
        assert path == "/proc/cpuinfo"
        return io.StringIO(CPUINFO.format(flags))

    monkeypatch.setattr(autocast_mod, "open", scripted, raising=False)
    assert cpu_has_fast_bf16() is fast
    assert resolve_bf16("auto") is fast


def test_no_cpuinfo_means_no_bf16(monkeypatch):
    def unreadable(*args, **kwargs):
        raise OSError("no /proc here")

    monkeypatch.setattr(autocast_mod, "open", unreadable, raising=False)
    assert cpu_has_fast_bf16() is False
    assert resolve_bf16("auto") is False


def test_explicit_settings_and_bad_values():
    assert resolve_bf16(True) is True
    assert resolve_bf16(False) is False
    for bad in ("yes", "Auto", 1, None):
        with pytest.raises(ValueError, match=re.escape(repr(bad))):
            resolve_bf16(bad)


@pytest.mark.parametrize("enabled", [True, False])
def test_autocast_wrapper(enabled):
    torch.manual_seed(0)
    module = TensorDictModule(torch.nn.Linear(4, 3), in_keys=["x"], out_keys=["y"])
    wrapped = Autocast(module, enabled=enabled)
    assert wrapped.in_keys == ["x"] and wrapped.out_keys == ["y"]
    td = wrapped(TensorDict({"x": torch.randn(5, 4)}, batch_size=[5]))
    assert td["y"].dtype == (torch.bfloat16 if enabled else torch.float32)
    assert all(p.dtype == torch.float32 for p in wrapped.parameters())
    assert not torch.is_autocast_enabled("cpu")  # only inside the call
