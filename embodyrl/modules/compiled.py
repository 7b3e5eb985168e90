"""A policy's mean action compiled ahead of time for this CPU (AOTInductor): the deployment
path when a call must fit a control period (the eager and ``torch.export`` modules run op by
op in Python; the compiled one is one native call).

    actor, _ = zoo.load_adaptive_policy("base_policy", "adapter_explicit")
    fast = compile_mean_action(actor)        # ~30-60 s of compilation on 2 cores
    action = fast(*example_inputs(actor))    # the eager mean action within 1e-5

The package holds compiled native code, so it is built here and loaded only by the call that
built it: :func:`compile_mean_action` never loads a package it did not just write (a package
from elsewhere would run its code when loaded). ``package_path`` keeps a copy for a C++ or
Python runtime on the same kind of machine (``torch._inductor.aoti_load_package``). Needs a C++
compiler (``g++``) where it compiles.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import torch
from torch import nn

from embodyrl.modules.export import export_mean_action, max_abs_difference

__all__ = ["compile_mean_action"]


def compile_mean_action(
    policy: nn.Module, package_path: str | Path | None = None, tolerance: float = 1e-5
) -> Callable[..., torch.Tensor]:
    """``policy``'s mean action (inputs as :func:`embodyrl.modules.export.example_inputs`,
    batch size dynamic) compiled by AOTInductor and checked against the eager module: a
    difference above ``tolerance`` is a ``RuntimeError``. ``package_path``: also keep the
    ``.pt2`` package there."""
    if shutil.which("g++") is None and shutil.which("c++") is None:
        raise RuntimeError("compiling a policy needs a C++ compiler (g++ or c++) on the PATH")
    program = export_mean_action(policy)
    with tempfile.TemporaryDirectory(prefix="embodyrl_aoti_") as tmp:
        built = Path(tmp) / "policy.pt2"
        with torch.no_grad():
            torch._inductor.aoti_compile_and_package(program, package_path=str(built))
        runner = torch._inductor.aoti_load_package(str(built))
        if package_path is not None:
            Path(package_path).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(built, package_path)
    diff = max_abs_difference(runner, policy)
    if diff > tolerance:
        raise RuntimeError(f"the compiled policy differs from the eager one by {diff:.3g}")
    return runner
