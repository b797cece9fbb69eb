"""Progress of a pipeline run, for whoever draws it (the command line's bars, a test).

The flow reports to the observer of the current context (:func:`observe`); by default
nobody listens. Prefect pickles the flow by value for Dask, so the flow reaches the
observer through :func:`current_observer` instead of holding the ``ContextVar``.
"""

from __future__ import annotations

from contextvars import ContextVar, Token
from typing import Protocol

from pcaimit.evolution import GenerationReport

__all__ = ["PipelineObserver", "current_observer", "observe"]


class PipelineObserver(Protocol):
    """Progress callbacks."""

    def stage(self, name: str, total: int) -> None:
        """A stage with ``total`` steps begins."""

    def advance(self, name: str) -> None:
        """One step of stage ``name`` is done."""

    def offspring(self, generation: int, done: int, total: int) -> None:
        """``done`` of the ``total`` offspring of ``generation`` are finished (first called
        with ``done = 0`` when the generation starts)."""

    def generation(self, report: GenerationReport, cached: bool) -> None:
        """A generation is done (``cached``: every offspring of it came from the cache)."""


class _Silent:
    def stage(self, name: str, total: int) -> None:
        pass

    def advance(self, name: str) -> None:
        pass

    def offspring(self, generation: int, done: int, total: int) -> None:
        pass

    def generation(self, report: GenerationReport, cached: bool) -> None:
        pass


_SILENT = _Silent()
_OBSERVER: ContextVar[PipelineObserver] = ContextVar("pcaimit_observer", default=_SILENT)


def current_observer() -> PipelineObserver:
    """The observer of this context."""
    return _OBSERVER.get()


def observe(observer: PipelineObserver) -> Token[PipelineObserver]:
    """Make ``observer`` receive the progress of the pipeline runs of this context.

    Returns:
        the token that ``reset`` takes to restore the previous observer.
    """
    return _OBSERVER.set(observer)
