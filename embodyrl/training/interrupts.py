"""Ctrl-C, SIGTERM and SIGHUP for a training loop (PPO and adapter training alike), never
half-way through an optimiser update.

Outside a protected section a signal raises ``KeyboardInterrupt`` at once (a long collection
or evaluation stops promptly). Inside one (an update and its counters) it is held until the
section ends and raised by :meth:`Interrupts.check`, so the checkpoint written on the way out
holds whole updates only. A torchrl loss interrupted mid-update also re-raised the signal as
an unrelated ``RuntimeError`` (its context managers), which the loop could not tell from a
real failure. A second signal while one is held raises at once and marks the state as not
worth saving (``forced``).

The handler says at once what happens next ("finishing this update, then saving") on stderr's
file descriptor, ignoring a dead terminal or pipe; ``signum`` keeps the first signal, and
``exit_code`` is what the recipe exits with after its save (130, 143, 129).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

from embodyrl.signals import exit_code, say_now, signal_name

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
HELD = "finishing this update, then saving (a second signal stops at once, without saving)"


class Interrupts:
    """``install()`` the handlers (or ``with Interrupts() as stop:``), wrap updates in
    ``stop.protected()``, call ``check()`` after each, ``restore()`` at the end."""

    def __init__(self) -> None:
        self.pending = False
        self.forced = False
        self.signum: int | None = None
        self._protected = False
        self._previous: dict[int, object] = {}

    @property
    def exit_code(self) -> int | None:
        """128 + the first signal's number, or None when none came."""
        return None if self.signum is None else exit_code(self.signum)

    def install(self) -> Interrupts:
        """Handle :data:`SIGNALS`, except those the process ignores (``nohup`` ignores SIGHUP,
        a background job SIGINT: they stay ignored)."""
        self._previous = {
            s: signal.signal(s, self._handle)
            for s in SIGNALS
            if signal.getsignal(s) is not signal.SIG_IGN
        }
        return self

    def restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    def __enter__(self) -> Interrupts:
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()

    def _handle(self, signum, frame) -> None:
        if self.signum is None:
            self.signum = signum
        name = signal_name(signum)
        if self._protected and not self.pending:
            self.pending = True  # finish the update first
            say_now(f"\n{name}: {HELD}")
            return
        if self._protected:
            self.forced = True  # asked twice: stop now, the state is half-updated
            say_now(f"\n{name} again: stopping now, without saving")
        else:
            say_now(f"\n{name}: stopping, then saving")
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


__all__ = ["HELD", "SIGNALS", "Interrupts"]
