"""Progress bars of ``pcaimit run`` on stderr (rich, which comes with prefect).

One bar per stage of the pipeline and one line per generation: a
:class:`~pcaimit_flows.progress.PipelineObserver`.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Bars"]


def _escape(text: str) -> str:
    from rich.markup import escape

    return escape(text)


class Bars:
    """Progress bars on stderr (rich, which comes with prefect)."""

    def __init__(self, case: str) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        self.case = case
        self.console = Console(stderr=True)
        self.progress = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=self.console,
            transient=False,
        )
        self.tasks: dict[str, Any] = {}

    def __enter__(self) -> Bars:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def stage(self, name: str, total: int) -> None:
        self.tasks[name] = self.progress.add_task(_escape(f"[{self.case}] {name}"), total=total)

    def advance(self, name: str) -> None:
        self.progress.advance(self.tasks[name])

    def offspring(self, generation: int, done: int, total: int) -> None:
        """One bar for the offspring of the current generation, reset when the next begins."""
        label = _escape(f"[{self.case}] offspring of generation {generation}")
        tid = self.tasks.get("offspring")
        if tid is None:
            self.tasks["offspring"] = self.progress.add_task(label, total=total, completed=done)
        elif done == 0:
            self.progress.reset(tid, total=total, description=label)
        else:
            self.progress.update(tid, completed=done)

    def generation(self, report: Any, cached: bool) -> None:
        tid = self.tasks["generations"]
        self.progress.update(tid, completed=report.generation)
        self.progress.console.print(
            _escape(
                f"[{self.case}] generation {report.generation}: tried {report.tried}, accepted "
                f"{report.accepted}, waiting {report.waiting}, coverage {report.coverage:.0%}, "
                f"{f'deferred {report.deferred}, ' if report.deferred else ''}"
                f"torque_avg {report.torque_avg:.2f}{' (cached)' if cached else ''}"
            ),
            highlight=False,
            soft_wrap=True,
        )

    def finish_generations(self) -> None:
        tid = self.tasks.get("generations")
        if tid is not None:
            task = self.progress.tasks[tid]
            self.progress.update(tid, total=task.completed)
