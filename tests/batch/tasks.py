"""Toy worker tasks for the supervisor tests (module-level, so spawned workers can import them)."""
from __future__ import annotations

import os
import time
from typing import Any


def echo(arg: dict[str, Any]) -> dict[str, Any]:
    """Return the argument after ``arg['sleep']`` seconds (default 0)."""
    time.sleep(float(arg.get("sleep", 0.0)))
    return {"status": "done", "echo": arg.get("value"), "pid": os.getpid()}


def hang(arg: dict[str, Any]) -> dict[str, Any]:
    """Never return (until killed)."""
    while True:
        time.sleep(0.5)


def die(arg: dict[str, Any]) -> dict[str, Any]:
    """Kill its own worker process, as a segfault in a solver library would."""
    os._exit(11)


def boom(arg: dict[str, Any]) -> dict[str, Any]:
    """Raise an unexpected exception."""
    raise RuntimeError("deliberate failure deep inside a task")
