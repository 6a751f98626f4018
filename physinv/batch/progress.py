"""Progress of a batch: a rich progress bar with per-trial status on a terminal, plain lines otherwise.

On a terminal (stderr is a tty) the bar shows done/total, counts of succeeded, failed and reused
trials, the trials running, and one line per finished trial above it. In logs and CI (no tty)
each event is one line: ``physinv batch: [12/40] walk07 optimal (objective 51.7, 1.23 s)``.
"""
from __future__ import annotations

import sys
from typing import Any, TextIO


class BatchProgress:
    """Reports trials starting and finishing; ``enabled=False`` is silent."""

    def __init__(self, total: int, *, label: str = "batch", enabled: bool = True, stream: TextIO | None = None,
                 tty: bool | None = None) -> None:
        self.total, self.label, self.enabled = total, label, enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.done = self.ok = self.failed = self.reused = 0
        self.running: list[str] = []
        self._bar: Any = None
        self._task: Any = None
        if enabled and self.tty:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(TextColumn("[bold cyan]physinv {task.fields[label]}[/]"), BarColumn(),
                                 MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.description}"),
                                 console=Console(file=self.stream), transient=False)
            self._bar.start()
            self._task = self._bar.add_task("", total=total, label=label)

    def message(self, text: str) -> None:
        """A free-form line (executor, worker plan, ...)."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.console.print(f"[cyan]physinv {self.label}:[/] {text}")
        else:
            print(f"physinv {self.label}: {text}", file=self.stream, flush=True)

    def started(self, key: str) -> None:
        """A trial began running in a worker."""
        self.running.append(key)
        self._refresh()

    def finished(self, key: str, status: str, success: bool, skipped: bool = False, detail: str = "",
                 announce: bool = True) -> None:
        """A trial finished (or was reused from an earlier run: ``skipped``); ``announce=False``: count only."""
        if key in self.running:
            self.running.remove(key)
        self.done += 1
        self.ok += bool(success)
        self.failed += not success
        self.reused += bool(skipped)
        if not self.enabled or not announce:
            if self._bar is not None:
                self._bar.advance(self._task)
            return
        text = f"{key} {'reused: ' if skipped else ''}{status}" + (f" ({detail})" if detail else "")
        if self._bar is not None:
            colour = "green" if success else "red"
            self._bar.console.print(f"  [{colour}]{'✓' if success else '✗'}[/] {text}")
            self._bar.advance(self._task)
            self._refresh()
        else:
            print(f"physinv {self.label}: [{self.done}/{self.total}] {text}", file=self.stream, flush=True)

    def _refresh(self) -> None:
        if self._bar is None:
            return
        run = ", ".join(self.running[:3]) + (" ..." if len(self.running) > 3 else "")
        self._bar.update(self._task, description=f"✓{self.ok} ✗{self.failed} reused {self.reused}"
                                                 + (f" | running {run}" if run else ""))

    def close(self) -> None:
        """Stop the bar (idempotent)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
