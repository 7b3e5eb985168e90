"""Output that a dead terminal or pipe cannot break, and what a signal's exit looks like.

``make train 2>&1 | tee log`` and Ctrl-C: the shell's SIGINT kills ``tee`` too, so every later
write of the training to stdout or stderr fails with ``BrokenPipeError``; a closed SSH session
does the same. A progress bar or a message must never stop the training or its final save
because of that: :func:`safe_stderr` (the progress bars' stream), :func:`say` and
:func:`say_now` swallow write errors, and a stream found dead is pointed at ``/dev/null`` so
the interpreter's own flush at exit cannot fail either (it would turn the exit code into 120).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from typing import TextIO

__all__ = [
    "Interrupted",
    "SafeStream",
    "exit_code",
    "flush_streams",
    "safe_stderr",
    "say",
    "say_now",
    "signal_name",
]


def _silence(stream: TextIO | None) -> None:
    """Point a dead stream's file descriptor at /dev/null (later writes and flushes succeed)."""
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    except OSError:
        pass
    finally:
        os.close(devnull)


class SafeStream:
    """A text stream whose ``write`` and ``flush`` never raise (see the module docstring)."""

    def __init__(self, stream: TextIO | None) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except (OSError, ValueError, AttributeError, RuntimeError):
            _silence(self._stream)
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except (OSError, ValueError, AttributeError, RuntimeError):
            _silence(self._stream)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def safe_stderr() -> SafeStream:
    """``sys.stderr`` behind a :class:`SafeStream` (for tqdm's ``file=``)."""
    return SafeStream(sys.stderr)


def say(*parts: object, file: TextIO | None = None) -> None:
    """``print(*parts, flush=True)`` that never raises (to stdout unless ``file``)."""
    stream = SafeStream(file or sys.stdout)
    stream.write(" ".join(str(p) for p in parts) + "\n")
    stream.flush()


def say_now(text: str) -> None:
    """Write ``text`` to stderr's file descriptor at once (unbuffered: safe in a signal
    handler, even while the main code is inside a write to the same stream)."""
    with contextlib.suppress(OSError):
        os.write(2, (text.rstrip("\n") + "\n").encode(errors="replace"))


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def exit_code(signum: int) -> int:
    """The shell's exit status of a process stopped by ``signum`` (130 for SIGINT, 143 for
    SIGTERM, 129 for SIGHUP)."""
    return 128 + int(signum)


class Interrupted(Exception):
    """A run stopped by a signal (``signum``), after its save: what called it must not count the
    run as finished, and the command exits with :attr:`exit_code`."""

    def __init__(self, signum: int, what: str = "the run"):
        super().__init__(f"{what} was stopped by {signal_name(signum)} (its last save is kept)")
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        return exit_code(self.signum)


def flush_streams() -> None:
    """Flush stdout and stderr, silencing a dead one (call before exiting)."""
    for stream in (sys.stdout, sys.stderr):
        SafeStream(stream).flush()
