"""One run per output folder: an exclusive lock on ``DIR/.physinv-batch.lock``.

The lock is an ``fcntl.flock`` held by the running process, so it is released by the system
however the process ends (SIGKILL included): a stale lock never blocks a rerun.
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from physinv.errors import PhysinvInputError

LOCK_NAME = ".physinv-batch.lock"


@contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """Hold the folder's lock for the block; PhysinvInputError when another run holds it."""
    path = Path(folder) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise PhysinvInputError(f"output folder {folder} is not writable: {exc}; choose another --out") from None
    try:
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover - not POSIX: no lock
            pass
        except OSError:
            other = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            raise PhysinvInputError(f"another physinv run (pid {other}) is using {folder}; wait for it to finish "
                                    "or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)
