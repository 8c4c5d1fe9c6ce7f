"""A progress bar for ``micropush run`` over the run's estimated virtual duration."""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn


def estimated_duration(machine: Any) -> float:
    """Upper bound (s) of a machine's virtual duration from its actions' lengths."""
    total = 0.0
    for state in getattr(machine, "states", {}).values():
        a = state.action
        if a is None:
            total += 1.0
        elif a.kind in ("tare", "wait"):
            total += a.duration
        elif a.kind == "move":
            total += a.distance / a.speed
        elif a.kind == "approach":
            total += (a.standoff + a.max_distance) / a.speed + 1.0
        elif a.kind == "probe":
            total += len(a.offsets) * (3 * a.standoff + a.max_distance) / a.speed + 1.0
        elif a.kind == "push":
            total += (a.standoff + a.max_distance + a.distance()) / a.speed + 1.0
        else:
            total += 1.0
    return max(total, 1e-3)


class RunProgress:
    """Shows virtual time, the current state and a bar on stderr (terminals only)."""

    def __init__(self, experiment: Any, enabled: bool = True) -> None:
        self.total = estimated_duration(experiment.run)
        self.enabled = enabled and sys.stderr.isatty()
        self._progress: Progress | None = None
        self._task: Any = None

    def __enter__(self) -> RunProgress:
        if self.enabled:
            self._progress = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.fields[vt]:.2f} s virtual"),
                TimeElapsedColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self._progress.start()
            self._task = self._progress.add_task("starting", total=self.total, vt=0.0)
        return self

    def notice(self, text: str) -> None:
        """One ``notice:`` line on stderr, through the bar when there is one."""
        if self._progress is not None:
            self._progress.console.print(f"notice: {text}", markup=False, highlight=False)
            self._progress.update(self._task, description="compiling")
        else:
            print(f"notice: {text}", file=sys.stderr, flush=True)

    def update(self, virtual_s: float, state: str) -> None:
        if self._progress is not None:
            self._progress.update(
                self._task,
                completed=min(virtual_s, self.total),
                description=state or "run",
                vt=virtual_s,
            )

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._progress is not None:
            self._progress.stop()


__all__ = ["RunProgress", "estimated_duration"]
