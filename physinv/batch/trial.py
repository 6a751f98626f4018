"""What a worker does for one trial: load or import, transform, solve, write the output folder.

:func:`run_trial` never raises for the trial's own trouble: a bad input file, an unwritable output
folder, a solver that fails, or an unexpected exception all come back as the summary row's
``status`` and ``error`` (an unexpected exception's traceback is written to ``error.json`` in the
trial's folder, not to the console). Physinv data warnings (documented repairs) are collected
into the row's ``warnings``.
"""
from __future__ import annotations

import datetime as dt
import os
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from physinv.errors import PhysinvError, PhysinvInputError

ERROR_FILE = "error.json"
STARTED_MARKER = ".physinv-trial.json"


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs for one trial (picklable)."""

    id: str
    kind: str  # "problem" | "opensim"
    inputs: dict[str, str]  # role -> path
    settings: Any  # physinv.settings.Settings (time_limit_s set here, parallel False)
    transforms: dict[str, float]
    import_options: dict[str, Any]
    out_dir: str
    input_hash: str
    key_record: dict[str, Any] = field(default_factory=dict)
    manifest: str = ""


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def run_trial(job: TrialJob) -> dict[str, Any]:
    """Solve one trial and write its folder; return its summary row (see :mod:`physinv.batch.summary`)."""
    started, t0 = utc_now(), time.perf_counter()
    row: dict[str, Any] = {"id": job.id, "output_dir": job.out_dir, "input_hash": job.input_hash,
                           "started_utc": started, "skipped": False}
    out = Path(job.out_dir)
    recorded: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as w:
            from physinv.io.sto import PhysinvDataWarning

            recorded = w
            warnings.simplefilter("always", PhysinvDataWarning)
            _check_writable(out)
            problem = load_problem(job, deadline=t0 + job.settings.time_limit_s if job.settings.time_limit_s else None)
            from physinv.solver.pipeline import solve

            t_solve = time.perf_counter()
            result = solve(problem, job.settings)
            solve_s = time.perf_counter() - t_solve
        from physinv.io.results import write_result

        wall = time.perf_counter() - t0
        row.update(status=result.status, success=bool(result.success), error=None if result.success else
                   failure_text(result), objective=_finite(result.objective), wall_s=wall, solve_s=solve_s,
                   finished_utc=utc_now(), finished_unix=time.time(), muscles=problem.n_muscles,
                   samples=problem.n_samples, warnings=_warning_texts(recorded))
        write_result(result, out, extra_summary={"batch": {**row, "manifest": job.manifest,
                                                           "key_record": job.key_record}})
        return row
    except PhysinvError as exc:
        row.update(status="error", success=False, error=str(exc))
    except MemoryError:
        row.update(status="error", success=False, error="out of memory; run fewer workers (--workers) or a shorter "
                                                         "or coarser trial (t0, t1, sample_rate)")
    except Exception as exc:  # noqa: BLE001 - reported in the summary, traceback in error.json
        row.update(status="error", success=False,
                   error=f"internal error: {type(exc).__name__}: {exc} (traceback in {out / ERROR_FILE})",
                   traceback=traceback.format_exc())
    row.update(wall_s=time.perf_counter() - t0, finished_utc=utc_now(), finished_unix=time.time(),
               warnings=_warning_texts(recorded))
    _write_error(out, row)
    row.pop("traceback", None)
    return row


def load_problem(job: TrialJob, deadline: float | None = None) -> Any:
    """The trial's problem: the problem file or the OpenSim import (kept as problem.npz), windowed."""
    from physinv.io.load import load_problem as load

    timeout = max(30.0, deadline - time.perf_counter()) if deadline else 1800.0
    save = Path(job.out_dir) / "problem.npz" if job.kind != "problem" else None
    return load(job.inputs, {**job.transforms, **job.import_options}, name=job.id, save_import_to=save,
                timeout_s=timeout)


def failure_text(result: Any) -> str:
    """Why a solved trial did not succeed: the failing blocks' statuses and infeasible dofs."""
    parts = [f"block {b.label}: {b.status}" + (f" (infeasible at dofs {sorted(b.infeasible)})" if b.infeasible else "")
             for b in result.blocks if not b.success]
    inf = (result.actuator_only or {}).get("infeasible") or {}
    if inf:
        parts.append(f"actuator-only dofs {sorted(inf)} cannot meet their moments")
    return f"solver status {result.status}" + (": " + "; ".join(parts) if parts else "")


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".physinv-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise PhysinvInputError(f"output folder {out} is not writable: {exc}; choose another --out or 'output'") from None


def _write_error(out: Path, row: dict[str, Any]) -> None:
    try:
        from physinv.io.results import write_json

        write_json(out / ERROR_FILE, row)
    except (OSError, PhysinvError):
        pass  # an unwritable folder is the error being reported


def _warning_texts(caught: list[warnings.WarningMessage]) -> list[str]:
    from physinv.io.sto import PhysinvDataWarning

    seen: list[str] = []
    for w in caught:
        if issubclass(w.category, PhysinvDataWarning) and str(w.message) not in seen:
            seen.append(str(w.message))
    return seen


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if v == v and abs(v) != float("inf") else None
