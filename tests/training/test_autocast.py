"""bf16 settings ("auto" follows the CPU's bf16 units) and the Autocast module wrapper."""

from __future__ import annotations

import io
import re

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictModuleBase

from embodyrl.modules import unique_rows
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


class RecordsContext(torch.nn.Module):
    """y = 2 x, recording whether it ran under CPU autocast and under ``every_row``."""

    def __init__(self):
        super().__init__()
        self.seen = []

    def forward(self, x):
        self.seen.append((torch.is_autocast_enabled("cpu"), unique_rows._EVERY_ROW[0]))
        return 2 * x


@pytest.mark.parametrize("every_row", [False, True])
def test_defaults_are_cpu_bf16_and_every_row_only_when_asked(every_row):
    inner = RecordsContext()
    module = TensorDictModule(inner, in_keys=["x"], out_keys=["y"])
    wrapped = Autocast(module, every_row=every_row) if every_row else Autocast(module)
    assert wrapped.enabled is True and wrapped.device_type == "cpu"
    td = wrapped(TensorDict({"x": torch.ones(2, 4)}, batch_size=[2]))
    assert inner.seen == [(True, every_row)]
    assert torch.equal(td["y"], torch.full((2, 4), 2.0))
    assert unique_rows._EVERY_ROW[0] is False  # restored after the call
    linear = Autocast(TensorDictModule(torch.nn.Linear(4, 3), in_keys=["x"], out_keys=["y"]))
    assert linear(TensorDict({"x": torch.ones(2, 4)}, [2]))["y"].dtype == torch.bfloat16


class Affine(TensorDictModuleBase):
    """y = factor x + offset, both given at call time (positionally and by name)."""

    in_keys, out_keys = ["x"], ["y"]

    def forward(self, td, factor=1.0, *, offset=0.0):
        return td.set("y", factor * td["x"] + offset)


def test_call_arguments_reach_the_wrapped_module():
    td = Autocast(Affine(), enabled=False)(TensorDict({"x": torch.ones(2)}, [2]), 3.0, offset=0.5)
    assert td["y"].tolist() == [3.5, 3.5]


def test_auto_reads_cpuinfo_as_utf8_text(monkeypatch, tmp_path):
    """The file is really opened with the wrapper's own arguments (a model name such as
    "Intel(R) Xeon(R)" may hold non-ASCII text)."""
    info = tmp_path / "cpuinfo"
    info.write_text("model name\t: Xeon\u00ae Platinum\nflags\t\t: fpu amx_bf16\n", "utf-8")
    real_open = open

    def redirected(path, *args, **kwargs):
        assert path == "/proc/cpuinfo"
        assert kwargs.get("encoding") == "utf-8", (args, kwargs)  # not the locale's encoding
        return real_open(info, *args, **kwargs)

    monkeypatch.setattr(autocast_mod, "open", redirected, raising=False)
    assert cpu_has_fast_bf16() is True
