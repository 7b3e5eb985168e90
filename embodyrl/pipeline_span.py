"""Where a training stage sits in its staged pipeline, for the progress bars.

:func:`embodyrl.training.pipeline.run_pipeline` runs each stage inside :func:`pipeline_span`;
a bar made there (PPO's :class:`embodyrl.training.progress.RunProgress`, a collection's, an
adapter run's) reads :func:`current_span` and shows the whole pipeline, not only its stage.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass

__all__ = ["PipelineSpan", "current_span", "pipeline_desc", "pipeline_span"]


@dataclass(frozen=True)
class PipelineSpan:
    """Where one stage sits in its pipeline: ``label`` (e.g. ``base_policy 6/8 base_drift``),
    the pipeline's share done before it and its own share, and the frames of the stages after
    it (``None`` when they are not all counted in frames, e.g. an adapter pipeline's)."""

    label: str
    start: float
    share: float
    frames_after: float | None


_SPAN: ContextVar[PipelineSpan | None] = ContextVar("pipeline_span", default=None)


@contextmanager
def pipeline_span(span: PipelineSpan) -> Iterator[None]:
    """Training bars made inside this block show the pipeline ``span`` belongs to."""
    token = _SPAN.set(span)
    try:
        yield
    finally:
        _SPAN.reset(token)


def pipeline_desc() -> str | None:
    """The description of another stage's bar (a collection's, an adapter run's) inside a
    pipeline: its stage and the pipeline's share done before it; ``None`` outside one."""
    span = current_span()
    return None if span is None else f"pipeline {span.label} ({span.start:.0%} before it)"


def current_span() -> PipelineSpan | None:
    """The span of the stage running now, or ``None`` outside a pipeline."""
    return _SPAN.get()
