"""Live progress of a run: phase, step, latest success rate, steps per second and ETA.

`quiet=True` prints one plain line per evaluation instead (for log files and CI).
"""

from __future__ import annotations

import sys
import time
from types import TracebackType

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn


class RunProgress:
    def __init__(self, quiet: bool = False):
        self.quiet = quiet
        self._progress: Progress | None = None
        self._task: TaskID | None = None
        self._success = "–"
        self._sps = 0.0
        self._phase = ""
        self._total = 0
        self._next_report = 0
        self._started = time.monotonic()

    def __enter__(self) -> RunProgress:
        if not self.quiet:
            self._progress = Progress(
                TextColumn("[bold]{task.fields[phase]:<11}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("success {task.fields[success]}"),
                TextColumn("{task.fields[sps]:.1f} steps/s"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=False,
            )
            self._progress.__enter__()
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        if self._progress is not None:
            self._progress.__exit__(kind, error, trace)

    def phase(self, name: str, total: int, completed: int = 0) -> None:
        """Start a phase (demos, pretraining, training) with its own bar."""
        self._phase = name
        self._total = total
        self._next_report = completed + max(total // 10, 1)
        if self._progress is not None:
            if self._task is not None:
                self._progress.update(self._task, visible=True)
            self._task = self._progress.add_task(
                name, total=total, completed=completed, phase=name, success=self._success, sps=0.0
            )
        else:
            self.log(f"{name}: {completed}/{total}")

    def advance(self, completed: int, sps: float | None = None) -> None:
        if sps is not None:
            self._sps = sps
        if self._progress is not None and self._task is not None:
            self._progress.update(self._task, completed=completed, success=self._success, sps=self._sps)
        elif self.quiet and completed >= self._next_report:  # a line every 10% in quiet mode
            self.log(f"{self._phase}: {completed}/{self._total}" + (f", {self._sps:.1f} steps/s" if sps else ""))
            self._next_report = completed + max(self._total // 10, 1)

    def evaluated(self, step: int, success_last: float, success_any: float, mean_return: float) -> None:
        self._success = f"{success_last:.2f}"
        if self._progress is not None and self._task is not None:
            self._progress.update(self._task, success=self._success)
        else:
            self.log(
                f"eval step {step}: success {success_last:.2f} (any step {success_any:.2f}), "
                f"return {mean_return:.1f}, {self._sps:.1f} steps/s"
            )

    def log(self, message: str) -> None:
        elapsed = time.monotonic() - self._started
        line = f"[{elapsed:7.0f}s] {message}"
        if self._progress is not None:
            self._progress.console.print(line)
        else:
            print(line, file=sys.stderr, flush=True)
