"""Write a Result to an output folder: OpenSim .sto and CSV tables, JSON summary, identified models.

Every file is written atomically (temporary file beside it, then ``os.replace``), and
``summary.json`` is written last: a folder with a ``summary.json`` holds a complete run. An
interrupted run leaves no half-written file that looks complete.

Files (columns keep the OpenSim muscle/actuator names):
  excitations.sto/.csv, activations.sto/.csv, forces.sto/.csv (N)
  actuator_controls.sto/.csv and actuator_forces.sto/.csv (N·m | N; reserves, residuals, coordinate actuators)
  phase1_*.csv and classical_*.csv when those phases ran
  emg.sto/.csv and emg_map.json (the problem's EMG envelopes and channel → muscle map), extra_*.csv
  (e.g. vertical ground reaction forces, N)
  identification.json (the identified linear activation models), summary.json (settings, versions,
  timings, statuses, per-block table, the problem's provenance)
"""
from __future__ import annotations

import datetime as _dt
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from physinv.errors import PhysinvInputError
from physinv.io.sto import atomic_write, write_table
from physinv.result import Result

COMPLETE_MARKER = "summary.json"


def default_output_dir(name: str, root: str | Path = "physinv-runs") -> Path:
    """``root/<name>-<UTC timestamp>``, with a numeric suffix so an earlier run is never overwritten."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "run"
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    base = Path(root) / f"{safe}-{stamp}"
    out, i = base, 1
    while out.exists():
        out = base.with_name(f"{base.name}-{i}")
        i += 1
    return out


def write_json(path: Path, obj: Any) -> Path:
    """JSON written atomically (NaN/inf become null)."""
    text = json.dumps(_clean(obj), indent=1)
    return atomic_write(Path(path), lambda f: f.write(text.encode("utf-8")))


def _clean(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if np.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _csv(path: Path, time: np.ndarray, columns: list[str], data: np.ndarray) -> Path:
    import pandas as pd

    df = pd.DataFrame(np.asarray(data), columns=columns)
    df.insert(0, "time", np.asarray(time))
    text = df.to_csv(index=False, float_format="%.10g")
    return atomic_write(path, lambda f: f.write(text.encode("utf-8")))


def _table(out: Path, stem: str, time: np.ndarray, columns: list[str], data: np.ndarray, sto: bool = True) -> list[Path]:
    files = [_csv(out / f"{stem}.csv", time, columns, data)]
    if sto and len(columns):
        files.append(write_table(out / f"{stem}.sto", time, columns, np.nan_to_num(data, nan=0.0), name=stem))
    return files


def write_result(result: Result, out: str | Path, *, extra_summary: dict[str, Any] | None = None) -> list[Path]:
    """Write all output files of ``result`` into folder ``out`` (created; must be writable)."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".physinv-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise PhysinvInputError(f"output folder {out} is not writable: {exc}; choose another with --out") from None
    marker = out / COMPLETE_MARKER
    if marker.exists():
        marker.unlink()  # the folder is being rewritten: it is not complete until the end
    t, m, a = result.time, result.muscle_names, result.actuator_names
    files: list[Path] = []
    files += _table(out, "excitations", t, m, result.excitation)
    files += _table(out, "activations", t, m, result.activation)
    files += _table(out, "forces", t, m, result.force)
    if a:
        files += _table(out, "actuator_controls", t, a, result.actuator_control)
        files += _table(out, "actuator_forces", t, a, result.actuator_force)
    files += _table(out, "joint_moments", t, result.dof_names, result.joint_moments, sto=True)
    files += _table(out, "muscle_moments", t, result.dof_names, result.muscle_moments, sto=False)
    for key, arr in result.phase1.items():
        files += _table(out, f"phase1_{key}", t, m, arr, sto=False)
    for key, arr in result.classical.items():
        cols = a if key == "actuator_control" else m
        if len(cols):
            files += _table(out, f"classical_{key}", t, cols, arr, sto=False)
    if result.emg is not None:
        files += _table(out, "emg", t, result.emg["channels"], result.emg["data"], sto=True)
        files.append(write_json(out / "emg_map.json", result.emg["muscle_map"]))
    for key, arr in result.extras.items():
        arr2 = arr.reshape(arr.shape[0], -1)
        files += _table(out, f"extra_{key}", t, [f"{key}_{i}" for i in range(arr2.shape[1])], arr2, sto=False)
    files.append(write_json(out / "identification.json", {"models": result.identification}))
    summary = result.summary()
    summary["provenance"] = result.provenance
    summary["files"] = sorted(p.name for p in files) + [COMPLETE_MARKER]
    if extra_summary:
        summary.update(extra_summary)
    files.append(write_json(marker, summary))
    return files


def is_complete(out: str | Path) -> bool:
    """True when ``out`` holds a complete run (its summary.json exists and parses)."""
    p = Path(out) / COMPLETE_MARKER
    try:
        json.loads(p.read_text())
        return True
    except (OSError, json.JSONDecodeError):
        return False
