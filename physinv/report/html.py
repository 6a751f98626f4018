"""One self-contained HTML report per trial, from the output folder's files alone.

``write_report(out_dir)`` reads the folder (:func:`physinv.io.results.read_result` and
``summary.json``), analyzes it (:func:`physinv.analysis.analyze_result`: gait events, EMG
agreement, reserves, peak forces, warnings), draws the figures and writes
``out_dir/report.html``: settings, solver statuses and timings, summary tables and figures, with
every image embedded (base64 PNG) so the file opens offline, anywhere. A ``random_starts.json``
(``RandomStartStudy.to_dict()``) or ``joint_reactions.csv`` in the folder adds its section.
"""
from __future__ import annotations

import datetime as _dt
import json
import warnings
from pathlib import Path
from typing import Any

from physinv.analysis.trial import analyze_result
from physinv.errors import PhysinvInputError
from physinv.io.results import read_result
from physinv.atomic import atomic_write
from physinv.report.markup import esc, page
from physinv.report.sections import RANDOM_STARTS_FILE, SECTIONS, ReportContext, failed_section
from physinv.result import Result

__all__ = ["REPORT_FILE", "render_report", "write_report"]

REPORT_FILE = "report.html"


def render_report(result: Result, *, summary: dict[str, Any] | None = None, out_dir: str | Path | None = None,
                  side: str | None = None, random_starts: dict[str, Any] | None = None) -> str:
    """The report of ``result`` as an HTML string (``summary`` defaults to ``result.summary()``)."""
    analysis = analyze_result(result, side)
    ctx = ReportContext(result, analysis, dict(summary) if summary is not None else result.summary(),
                        Path(out_dir) if out_dir is not None else None, random_starts)
    from physinv import __version__

    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    body = "\n".join(_section(s, ctx) for s in SECTIONS)
    body += (f"<footer class='muted'><p>Written by physinv {esc(__version__)} on {esc(stamp)}. Method: Pipeleers et al. "
             "(2008), physiological inverse of measured motion (convex Phase I hot-starts the exact Phase II).</p></footer>")
    return page(f"physinv report — {result.name}", body)


def _section(section: Any, ctx: ReportContext) -> str:
    """One section's HTML; a section that fails shows its error in its place (never stops the report)."""
    try:
        return section(ctx)
    except Exception as exc:  # noqa: BLE001 - any failure of one figure or table must leave the others
        warnings.warn(f"report section {getattr(section, '__name__', section)} failed ({type(exc).__name__}: {exc}); "
                      "the report shows the error in its place", RuntimeWarning, stacklevel=2)
        return failed_section(section, exc)


def _read_json(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise PhysinvInputError(f"{path}: not valid JSON ({exc}); delete or rewrite it") from None


def write_report(out_dir: str | Path, *, path: str | Path | None = None, side: str | None = None) -> Path:
    """Write ``out_dir/report.html`` (or ``path``) for the run in ``out_dir``; returns the path.

    ``side`` ('r' or 'l') chooses the reference foot of the gait axis (default: the EMG's side, else the
    first of right and left with a full gait cycle, else right).
    """
    out = Path(out_dir)
    result = read_result(out)
    summary = _read_json(out / "summary.json") or {}
    studies = _read_json(out / RANDOM_STARTS_FILE)
    try:
        text = render_report(result, summary=summary, out_dir=out, side=side, random_starts=studies)
    except (TypeError, ValueError, KeyError, AttributeError, IndexError) as exc:
        # physinv wrote these files; values of the wrong type mean they were edited or damaged
        raise PhysinvInputError(f"{out}: summary.json or {RANDOM_STARTS_FILE} holds values physinv did not write "
                                f"({type(exc).__name__}: {exc}); re-run the solve into this folder") from None
    target = Path(path) if path is not None else out / REPORT_FILE
    return atomic_write(target, lambda f: f.write(text.encode("utf-8")))
