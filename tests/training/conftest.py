"""The signal tests need the handlers a foreground process has: a runner started in the
background (``cmd &``, ``nohup``) ignores SIGINT or SIGHUP, and ``Interrupts`` leaves an ignored
signal ignored (on purpose). Each test here starts from the foreground's handlers."""

from __future__ import annotations

import signal

import pytest

FOREGROUND = {
    signal.SIGINT: signal.default_int_handler,
    signal.SIGTERM: signal.SIG_DFL,
    signal.SIGHUP: signal.SIG_DFL,
}


@pytest.fixture(autouse=True)
def foreground_signal_handlers():
    previous = {s: signal.signal(s, h) for s, h in FOREGROUND.items()}
    yield
    for s, h in previous.items():
        signal.signal(s, h)
