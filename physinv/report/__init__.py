"""Figures and self-contained HTML reports of physinv runs.

* :func:`plot` (``plot(result, kind, muscles, ax)``), from :mod:`~physinv.report.plots` — the figures (excitation vs EMG, classical vs physiological
  forces, random starts, joint moments with reserves, activation heat map, identification fit,
  gait events), each a function of a Result;
* :mod:`~physinv.report.html` — ``write_report(out_dir)`` → ``out_dir/report.html``;
* :mod:`~physinv.report.batch` — ``write_batch_report(run_dirs, path)``, one page over many runs.

Matplotlib is imported only when a figure is drawn; the report writer uses
``matplotlib.figure.Figure`` objects (no pyplot, no GUI backend).
"""
from __future__ import annotations

from physinv.report.batch import write_batch_report
from physinv.report.html import REPORT_FILE, render_report, write_report
from physinv.report.plots import plot

__all__ = ["plot", "write_report", "render_report", "write_batch_report", "REPORT_FILE"]
