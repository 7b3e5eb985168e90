"""Known hazard of GPU installs: with ``MUJOCO_GL=egl`` (what headless GPU servers set) and
torch's CUDA build, ``import dm_control.mjcf`` then ``import triton`` crashed the process
(SIGSEGV, issue 29). The GPU path imports both; it must survive. Runs in a subprocess, so a
crash fails this test instead of the session; skipped where triton is absent (the CPU wheel
of torch ships without it)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import pytest

GPU_PATH_IMPORTS = "import embodyrl; import dm_control.mjcf; import triton; print('ok')"


@pytest.mark.skipif(importlib.util.find_spec("triton") is None, reason="triton not installed")
def test_egl_dm_control_then_triton_does_not_crash():
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run(
        [sys.executable, "-c", GPU_PATH_IMPORTS],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, f"rc {done.returncode}: {done.stderr[-2000:]}"
    assert done.stdout.strip().endswith("ok")
