"""Progress of the OpenSim worker: stage lines in its log, shown by the parent while it waits.

The worker prints ``@physinv-progress {"stage": ..., "done": i, "total": n}`` lines (standard
library only, `emit`); the parent (`WorkerProgress`) reads them from the log file while polling the
worker. Imports shorter than `QUIET_S` show nothing; longer ones show one self-updating line on a
terminal (stderr is a TTY) and otherwise go to the ``physinv.io.opensim`` logger as plain lines, one
per stage.
"""
from __future__ import annotations

import contextlib
import json
import logging
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

PREFIX = "@physinv-progress "
QUIET_S = 3.0
log = logging.getLogger("physinv.io.opensim")


def emit(stage: str, done: int | None = None, total: int | None = None, facts: dict | None = None) -> None:
    """Worker side: report the current stage (and how far it is); ``facts``: what the parent may use
    before the worker ends (JSON values; see `on_worker_facts`)."""
    line = dict(stage=stage, done=done, total=total)
    if facts:
        line["facts"] = facts
    print(PREFIX + json.dumps(line), flush=True)


_LISTENERS: list[Callable[[dict], None]] = []


@contextlib.contextmanager
def on_worker_facts(listener: Callable[[dict], None]) -> Iterator[None]:
    """Within the block, call ``listener(facts)`` (in the waiting thread) for each ``facts`` dict a
    worker reports while it runs, e.g. the muscles' time constants once the model is built, so work
    that needs only those can overlap the rest of the import; and ``{"worker_started": True}`` when
    a worker process has been started (`worker_started`). A listener that raises is dropped
    with a log line: it can only lose the overlap, never the import."""
    _LISTENERS.append(listener)
    try:
        yield
    finally:
        if listener in _LISTENERS:  # a failing one is already gone
            _LISTENERS.remove(listener)


def worker_started() -> None:
    """Parent side: tell the listeners ``{"worker_started": True}`` once a worker process runs."""
    _tell({"worker_started": True})


def _tell(facts: dict) -> None:
    for fn in list(_LISTENERS):
        try:
            fn(facts)
        except Exception as exc:  # noqa: BLE001 - an optimization must not fail the import
            log.warning("worker facts listener %r failed: %s", fn, exc)
            _LISTENERS.remove(fn)


def steps(total: int, n: int = 10) -> set[int]:
    """About ``n`` evenly spaced indices of range(total) at which to emit."""
    return {min(total - 1, round(k * total / n)) for k in range(1, n + 1)} if total > 0 else set()


class WorkerProgress:
    """Parent side: follow the worker's log while it runs."""

    def __init__(self, log_path: Path, task: str, stream=None):
        self.path, self.task = Path(log_path), task
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.pos = 0
        self.current: dict | None = None
        self.logged_stage: str | None = None
        self.shown = False

    def _read(self) -> None:
        try:
            with open(self.path, "r", errors="replace") as f:
                f.seek(self.pos)
                chunk = f.read()
        except OSError:
            return
        lines = chunk.split("\n")
        self.pos += len(chunk.encode(errors="replace")) - len(lines[-1].encode(errors="replace"))
        for line in lines[:-1]:
            if line.startswith(PREFIX):
                try:
                    self.current = json.loads(line[len(PREFIX):])
                except ValueError:
                    continue
                if self.current.get("facts"):
                    _tell(self.current["facts"])

    def poll(self) -> None:
        self._read()
        elapsed = time.perf_counter() - self.t0
        if self.current is None or elapsed < QUIET_S:
            return
        c = self.current
        frac = f" {c['done']}/{c['total']}" if c.get("total") else ""
        if self.tty:
            self.stream.write(f"\r{self.task}: {c['stage']}{frac} ({elapsed:.0f} s)\033[K")
            self.stream.flush()
            self.shown = True
        elif c["stage"] != self.logged_stage:
            log.info("%s: %s (%.1f s)", self.task, c["stage"], elapsed)
            self.logged_stage = c["stage"]

    def close(self) -> None:
        if self.shown:
            self.stream.write(f"\r{self.task}: done ({time.perf_counter() - self.t0:.1f} s)\033[K\n")
            self.stream.flush()
