"""Start a recipe run in a subprocess and SIGKILL it at a chosen point (the kill-and-resume
tests of the PPO and adapter recipes)."""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path


def sigkill_when(
    cmd: Sequence[str], cwd: Path, env: Mapping[str, str], ready: Callable[[], bool], poll: float
) -> None:
    """Run ``cmd``, SIGKILL it once ``ready()`` holds (checked every ``poll`` s) and assert that
    the kill, not the run's own end, stopped it."""
    proc = subprocess.Popen(
        list(cmd), cwd=cwd, env=dict(env), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        while proc.poll() is None and not ready():
            time.sleep(poll)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"
