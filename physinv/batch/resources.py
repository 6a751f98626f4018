"""Memory-aware worker counts: as many workers as cores, fewer when memory would run out.

A trial's memory is estimated from its size without loading it: the problem file's ``lmt``
array holds K·J float64 values (its size is read from the zip directory, nothing is
decompressed). Measured on this project's 80-muscle walking trial (K = 114): a worker with the
solver libraries imported holds ~130 MB, a full solve adds ~8 KB per muscle-sample; the
estimate below keeps a margin of three. OpenSim-input trials also run OpenSim in a subprocess.
"""
from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

from physinv.batch.manifest import TrialSpec

WORKER_BASE_BYTES = 400e6
"""Memory of a worker process with numpy, cvxpy and CasADi imported, with margin (B)."""
PER_MUSCLE_SAMPLE_BYTES = 24e3
"""Solver memory per muscle-sample (J·K) of a trial, with margin (B)."""
OPENSIM_IMPORT_BYTES = 1.5e9
"""Extra memory of the OpenSim subprocess importing a trial (B)."""
MEMORY_FRACTION = 0.8
"""Share of the available memory the workers may plan to use."""


def muscle_samples(problem_file: Path) -> int | None:
    """K·J of a problem (or bundle) file from its zip directory; None when unknown."""
    try:
        with zipfile.ZipFile(problem_file) as z:
            size = z.getinfo("lmt.npy").file_size
    except (OSError, KeyError, zipfile.BadZipFile, ValueError):
        return None
    return max(0, (size - 128) // 8)


def estimate_trial_bytes(spec: TrialSpec) -> float:
    """Estimated peak memory of one trial in a worker (B)."""
    if spec.kind == "opensim":
        return WORKER_BASE_BYTES + OPENSIM_IMPORT_BYTES + PER_MUSCLE_SAMPLE_BYTES * 100 * 200
    kj = muscle_samples(spec.problem) if spec.problem is not None else None
    return WORKER_BASE_BYTES + PER_MUSCLE_SAMPLE_BYTES * (kj if kj is not None else 100 * 200)


def available_bytes() -> float:
    """Memory available to new processes now (B)."""
    try:
        import psutil

        return float(psutil.virtual_memory().available)
    except ImportError:  # pragma: no cover - psutil comes with distributed
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


@dataclass(frozen=True)
class WorkerPlan:
    """How many workers, and why (printed by the CLI)."""

    workers: int
    reason: str


def plan_workers(requested: int | None, n_tasks: int, per_task_bytes: float, *, cpus: int | None = None,
                 available: float | None = None) -> WorkerPlan:
    """Workers = min(requested or the core count, tasks, what memory allows); at least 1."""
    cpus = cpus or os.cpu_count() or 1
    available = available_bytes() if available is None else available
    by_memory = max(1, math.floor(MEMORY_FRACTION * available / max(per_task_bytes, 1.0)))
    want = requested if requested is not None else cpus
    n = max(1, min(want, max(n_tasks, 1), by_memory))
    why = [f"{'requested ' + str(requested) if requested is not None else str(cpus) + ' cores'}",
           f"{n_tasks} task(s)", f"{available / 1e9:.1f} GB available, <= {per_task_bytes / 1e9:.2f} GB per task"]
    reason = f"{n} worker(s) ({'; '.join(why)})"
    if by_memory < min(want, max(n_tasks, 1)):
        reason += f": memory allows only {by_memory}"
    return WorkerPlan(n, reason)
