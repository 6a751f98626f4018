"""The batch summary: one row per trial, as ``summary.csv`` and ``summary.json`` (atomic writes).

Row fields (CSV columns, in order):

==============  ===========================================================================
id              the manifest id
status          solver exit class (optimal, acceptable, iteration_limit, time_limit, infeasible,
                error), or interrupted / not_run after Ctrl-C
success         true for optimal and acceptable
skipped         true when complete outputs of the same key existed and were reused
error           why the trial did not succeed (file, column, muscle, dof or time named)
objective       final objective value
wall_s          the trial's wall time in its worker (s); solve_s: of which solving (s)
started_utc     when it started / finished_utc: when it finished (UTC, of the run that computed it)
attempts        runs of the trial in this batch (a crashed worker is retried once)
worker          pid@host (local) or the Dask worker address
muscles         J / samples: K of the solved problem
warnings        number of physinv data warnings (texts in summary.json)
output_dir      the trial's output folder
input_hash      the trial's content key (input file sha256s + settings, see physinv.batch.hashing)
==============  ===========================================================================
"""
from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any, Mapping, Sequence

from physinv.io.results import write_json
from physinv.atomic import atomic_write

FIELDS = ("id", "status", "success", "skipped", "error", "objective", "wall_s", "solve_s", "started_utc",
          "finished_utc", "attempts", "worker", "muscles", "samples", "warnings", "output_dir", "input_hash")


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """The CSV of ``rows`` with the columns `FIELDS` (lists shown by their length)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        cells = {k: _cell(r.get(k)) for k in FIELDS}
        w.writerow(cells)
    return buf.getvalue()


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return len(v)
    if isinstance(v, float):
        return f"{v:.10g}"
    return v


def write_summary(out: Path, rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> None:
    """Write ``out/summary.json`` ({"batch": meta, "counts": ..., "trials": rows}) and ``out/summary.csv``."""
    text = csv_text(rows)
    atomic_write(Path(out) / "summary.csv", lambda f: f.write(text.encode("utf-8")))
    write_json(Path(out) / "summary.json", {"batch": dict(meta), "counts": counts(rows),
                                            "trials": [{k: r.get(k) for k in FIELDS} for r in rows]})


def counts(rows: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """Trials in total, succeeded, failed, skipped, and per status."""
    c: dict[str, int] = {"total": len(rows), "succeeded": sum(bool(r.get("success")) for r in rows),
                         "skipped": sum(bool(r.get("skipped")) for r in rows)}
    c["failed"] = c["total"] - c["succeeded"]
    for r in rows:
        key = f"status_{r.get('status')}"
        c[key] = c.get(key, 0) + 1
    return c


def report_markdown(rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> str:
    """A Markdown report: counts, the trial table, and each failure's error."""
    c = counts(rows)
    lines = [f"# Batch {meta.get('manifest', '')}", "",
             f"{c['total']} trials: {c['succeeded']} succeeded, {c['failed']} failed, {c['skipped']} reused from "
             f"an earlier run; executor {meta.get('executor', '')}; wall time {meta.get('wall_s', 0):.1f} s.", "",
             "| id | status | objective | wall s | reused | output |", "|---|---|---|---|---|---|"]
    for r in rows:
        obj = r.get("objective")
        wall = r.get("wall_s")
        lines.append(f"| {r.get('id')} | {r.get('status')} | {'' if obj is None else f'{obj:.6g}'} | "
                     f"{'' if wall is None else f'{wall:.2f}'} | {'yes' if r.get('skipped') else ''} | "
                     f"{r.get('output_dir') or ''} |")
    failed = [r for r in rows if not r.get("success")]
    if failed:
        lines += ["", "## Failures", ""]
        lines += [f"* **{r.get('id')}** ({r.get('status')}): {r.get('error')}" for r in failed]
    return "\n".join(lines) + "\n"
