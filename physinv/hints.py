"""Fix-it hints in the syntax of the interface in use: CLI flags on the command line, Python
arguments in the API.

Messages that suggest a fix call :func:`hint` with both spellings; ``physinv``'s command line runs
inside :func:`cli_hints`, everything else gets the Python spelling.

>>> hint(python="extra_coordinate_actuators=[('lumbar_extension', 100.0, -1.0, 1.0)]",
...      cli="--coordinate-actuator lumbar_extension:100:-1:1")
"extra_coordinate_actuators=[('lumbar_extension', 100.0, -1.0, 1.0)]"
>>> with cli_hints():
...     hint(python="phases=('phase1',)", cli="--phases phase1")
'--phases phase1'
"""
from __future__ import annotations

import contextlib
import contextvars
from typing import Iterator

__all__ = ["hint", "cli_hints", "in_cli"]

_STYLE: contextvars.ContextVar[str] = contextvars.ContextVar("physinv_hint_style", default="python")


def in_cli() -> bool:
    """True inside the ``physinv`` command (hints use CLI flags)."""
    return _STYLE.get() == "cli"


def hint(*, python: str, cli: str) -> str:
    """``cli`` inside the command line, ``python`` otherwise."""
    return cli if in_cli() else python


@contextlib.contextmanager
def cli_hints() -> Iterator[None]:
    """Hints in CLI syntax within this block (used by ``physinv.cli.main``)."""
    token = _STYLE.set("cli")
    try:
        yield
    finally:
        _STYLE.reset(token)
