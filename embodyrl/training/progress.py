"""The training bar: progress towards whichever limit ends the run first, with a true ETA.

A run stops at ``total_frames`` or after ``max_minutes`` of wall clock, whichever comes first
(and earlier when its stop criteria are met). ``RunProgress`` shows the fraction of the
limit that binds now and the time left to it: the cap's remaining minutes, or the remaining
frames at this session's frame rate, whichever is shorter.

Inside a staged pipeline (:mod:`embodyrl.pipeline_span`), the same bar shows
the whole pipeline: its share done, the stage's name, and the time left to the pipeline's end
(this stage's, plus the later stages' frames at this session's rate) beside the stage's.
"""

from __future__ import annotations

import math
from typing import IO

from tqdm import tqdm

from embodyrl.pipeline_span import current_span

__all__ = ["RunProgress", "binding_limit"]

STEPS = 1000  # the bar's resolution


def binding_limit(
    frames: int,
    wall_s: float,
    total_frames: int,
    max_minutes: float | None,
    fps: float | None,
) -> tuple[str, float, float]:
    """(``"time"`` or ``"frames"``, fraction done of that limit, seconds left to it).

    ``fps`` is the frame rate so far (``None`` or 0: unknown, then the frames' ETA is
    unknown, ``inf``, and a time cap binds whenever there is one)."""
    frames_left = max(total_frames - frames, 0)
    frames_eta = frames_left / fps if fps else (0.0 if frames_left == 0 else math.inf)
    if max_minutes is not None:
        cap_s = 60.0 * max_minutes
        time_eta = max(cap_s - wall_s, 0.0)
        if time_eta <= frames_eta:
            return "time", min(wall_s / cap_s, 1.0), time_eta
    return "frames", min(frames / total_frames, 1.0), frames_eta


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class RunProgress:
    """A tqdm bar over the binding limit of one training session.

    ``update(frames, wall_s, **postfix)`` after every iteration with the run's counters
    (all sessions); the frame rate is this session's (its frames over its wall clock).
    """

    def __init__(
        self,
        total_frames: int,
        max_minutes: float | None,
        frames: int,
        wall_s: float,
        file: IO[str] | None = None,
    ) -> None:
        self.total_frames, self.max_minutes = total_frames, max_minutes
        self.frames0, self.wall0 = frames, wall_s
        self.span = current_span()
        self.bar = tqdm(
            total=STEPS,
            file=file,
            bar_format="{desc} {percentage:3.0f}%|{bar}| {unit}",  # unit: the text after the bar
            dynamic_ncols=True,
        )
        self.update(frames, wall_s)

    def describe(self, frames: int, wall_s: float) -> tuple[str, float, str]:
        """(the bar's description, fraction done, its postfix prefix: elapsed < left)."""
        session_s = wall_s - self.wall0
        done = frames - self.frames0
        fps = done / session_s if done and session_s > 0 else None
        kind, fraction, eta = binding_limit(
            frames, wall_s, self.total_frames, self.max_minutes, fps
        )
        if kind == "time":
            desc = f"time cap {self.max_minutes:g} min"
        else:
            desc = f"{self.total_frames:,} frames"
        rate = f", {fps:,.0f} frames/s" if fps else ""
        clock = f"{_clock(wall_s)}<{_clock(eta)} left"
        if self.span is not None:
            span = self.span
            desc = f"pipeline {span.label} ({desc})"
            fraction = span.start + span.share * fraction
            after = span.frames_after
            total_eta = eta + (after / fps if fps and after is not None else 0.0)
            known = after is not None and (after == 0 or fps)
            clock += f" in the stage, {_clock(total_eta) if known else '?'} in the pipeline"
        return desc, fraction, clock + rate

    def update(self, frames: int, wall_s: float, **postfix: object) -> None:
        desc, fraction, clock = self.describe(frames, wall_s)
        self.bar.set_description_str(desc, refresh=False)
        extra = ", ".join(f"{k}={v}" for k, v in postfix.items())
        self.bar.unit = f"{clock}, {frames:,} frames" + (f", {extra}" if extra else "")
        self.bar.n = round(fraction * STEPS)
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()
