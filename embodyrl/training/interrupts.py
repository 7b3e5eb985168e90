"""Ctrl-C / SIGTERM for the training loop, never half-way through an optimiser update.

Outside a protected section a signal raises ``KeyboardInterrupt`` at once (a long collection
or evaluation stops promptly). Inside one (the PPO update and the iteration counters) it is
held until the section ends and raised by :meth:`Interrupts.check`, so the checkpoint written
on the way out holds the weights, counters and collector state of one whole iteration. A
torchrl loss interrupted mid-update also re-raised the signal as an unrelated ``RuntimeError``
(its context managers), which the loop could not tell from a real failure. A second signal
while one is held raises at once and marks the state as not worth saving (``forced``).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupts:
    """``install()`` the handlers (or ``with Interrupts() as stop:``), wrap updates in
    ``stop.protected()``, call ``check()`` after each, ``restore()`` at the end."""

    def __init__(self) -> None:
        self.pending = False
        self.forced = False
        self._protected = False
        self._previous: dict[int, object] = {}

    def install(self) -> Interrupts:
        self._previous = {s: signal.signal(s, self._handle) for s in SIGNALS}
        return self

    def restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def __enter__(self) -> Interrupts:
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()

    def _handle(self, signum, frame) -> None:
        if self._protected and not self.pending:
            self.pending = True  # finish the update first
            return
        if self._protected:
            self.forced = True  # asked twice: stop now, the state is half-updated
        raise KeyboardInterrupt

    @contextmanager
    def protected(self) -> Iterator[None]:
        """A section a signal must not cut (it is held until the section ends)."""
        self._protected = True
        try:
            yield
        finally:
            self._protected = False

    def check(self) -> None:
        """Raise the held signal, if any, as ``KeyboardInterrupt``."""
        if self.pending:
            self.pending = False
            raise KeyboardInterrupt


__all__ = ["Interrupts"]
