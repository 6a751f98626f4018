"""A summary page over several runs: one row per trial (status, time, EMG agreement, reserves,
warnings) with links to each trial's report.html, and a figure of the EMG correlations."""
from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from physinv.analysis.trial import analyze_result
from physinv.errors import PhysinvInputError
from physinv.io.results import read_result
from physinv.atomic import atomic_write
from physinv.report.html import REPORT_FILE, _read_json
from physinv.report.markup import badge, esc, figure, fmt, page, table

__all__ = ["write_batch_report", "batch_rows", "expand_run_dirs", "default_batch_path"]

BATCH_FILE = "batch_report.html"


def _is_run(d: Path) -> bool:
    s = _read_json(d / "summary.json")
    return bool(s) and "blocks" in s


def expand_run_dirs(dirs: Sequence[str | Path]) -> list[Path]:
    """Run folders of ``dirs``: a run folder itself, or every complete trial of a `physinv batch`
    folder (``DIR/trials/*``). An error names a folder that is neither."""
    out: list[Path] = []
    for d in map(Path, dirs):
        if _is_run(d):
            out.append(d)
            continue
        trials = sorted(t for t in (d / "trials").glob("*") if t.is_dir() and _is_run(t)) if (d / "trials").is_dir() else []
        if not trials:
            raise PhysinvInputError(f"{d}: not a complete physinv run (no summary.json with a block table) and not a "
                                    "batch folder with complete trials/; give the folder a solve wrote with --out")
        out.extend(trials)
    return out


def default_batch_path(dirs: Sequence[str | Path]) -> Path:
    """``batch_report.html`` in the common parent of ``dirs`` (or inside a single batch folder)."""
    paths = [Path(d).resolve() for d in dirs]
    if len(paths) == 1:
        return paths[0] / BATCH_FILE
    return Path(os.path.commonpath([str(p.parent) for p in paths])) / BATCH_FILE


def batch_rows(run_dirs: Sequence[str | Path]) -> list[dict[str, Any]]:
    """Key numbers of each run folder (read from its files)."""
    rows = []
    for d in run_dirs:
        d = Path(d)
        result = read_result(d)
        summary = _read_json(d / "summary.json") or {}
        a = analyze_result(result).summary()
        w = a["worst_reserve"]
        rows.append({
            "dir": d, "name": result.name, "status": result.status, "samples": int(result.time.size),
            "muscles": len(result.muscle_names), "wall_s": summary.get("wall_s"), "objective": summary.get("objective"),
            "emg_tracking": (result.settings.get("objective") or {}).get("emg_tracking", 0) or 0,
            "emg_median_r": (a["emg"] or {}).get("median_r"), "emg_agreement_pct": (a["emg"] or {}).get("mean_agreement_pct"),
            "emg_r": a["emg_r"], "reserves_pass": a["reserves_pass"],
            "worst_reserve_pct": 100 * w["ratio"] if w else None, "worst_reserve_dof": w["dof"] if w else None,
            "warnings": len(a["warnings"]), "has_report": (d / REPORT_FILE).is_file(),
        })
    return rows


def _emg_figure(rows: list[dict[str, Any]]) -> str:
    import matplotlib
    from matplotlib.figure import Figure

    chans = sorted({c for r in rows for c in r["emg_r"]})
    if not chans:
        return ""
    with matplotlib.rc_context({"font.size": 9}):
        from physinv.report.gait_axes import new_figure

        fig = new_figure(Figure(), (max(6.0, 0.9 * len(chans) + 2), 3.4 + 0.2 * len(rows)), left=0.7, right=0.2,
                         top=0.35 + 0.2 * len(rows), bottom=0.6)
        ax = fig.subplots()
        width = 0.8 / len(rows)
        for i, r in enumerate(rows):
            vals = [r["emg_r"].get(c, np.nan) for c in chans]
            ax.bar(np.arange(len(chans)) + (i - (len(rows) - 1) / 2) * width, vals, width,
                   label=f"{r['name']} ({r['dir'].name})" + (f", EMG weight {r['emg_tracking']:g}" if r["emg_tracking"] else ""))
        ax.set_xticks(range(len(chans)), [c.replace("_", "\n") for c in chans], fontsize=7.5)
        ax.set_ylabel("Pearson r, excitation vs EMG")
        ax.set_ylim(min(0.0, np.nanmin([v for r in rows for v in r["emg_r"].values()] + [0])) - 0.05, 1.05)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.legend(fontsize=7.5, loc="lower left", bbox_to_anchor=(0, 1.0), ncols=2, frameon=False)
        return figure(fig, "EMG correlations per trial", "Correlation of the computed excitation with each EMG channel, "
                      "per trial.", "fig-batch-emg")


def write_batch_report(run_dirs: Sequence[str | Path], path: str | Path) -> Path:
    """Write the batch summary page of ``run_dirs`` to ``path`` (links to each run's report.html)."""
    if not run_dirs:
        raise PhysinvInputError("write_batch_report needs at least one run folder")
    target = Path(path)
    rows = batch_rows(run_dirs)
    table_rows = []
    for r in rows:
        link = os.path.relpath(r["dir"] / REPORT_FILE, target.parent.resolve() if target.parent.exists() else target.parent)
        table_rows.append([r["name"], str(r["dir"]), r["status"], r["samples"], r["muscles"], fmt(r["wall_s"], ".1f"),
                           fmt(r["objective"], ".5g"), fmt(r["emg_tracking"], "g"), fmt(r["emg_median_r"], ".2f"),
                           fmt(r["emg_agreement_pct"], ".0f"), "yes" if r["reserves_pass"] else "NO",
                           f"{fmt(r['worst_reserve_pct'], '.2g')} ({r['worst_reserve_dof'] or '–'})", r["warnings"]])
        r["link"] = link
    tab = table(["trial", "folder", "status", "samples", "muscles", "wall s", "objective", "EMG weight", "EMG median r",
                 "on/off agreement (%)", "reserves ≤ 5 %", "worst reserve (% of peak)", "warnings"], table_rows,
                numeric=(3, 4, 5, 6, 7, 8, 9, 12))
    links = "".join(
        f"<li>{badge(r['status'])} <a href=\"{esc(r['link'])}\">{esc(r['name'])} — {esc(r['dir'])}</a></li>" if r["has_report"]
        else f"<li>{badge(r['status'])} {esc(r['name'])} — {esc(r['dir'])} (no report.html yet: "
             f"<code>physinv report {esc(r['dir'])}</code>)</li>" for r in rows)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    body = (f"<header><h1>physinv batch summary — {len(rows)} run(s)</h1><p class='lead'>Written {esc(stamp)}.</p></header>"
            f"<section><h2>Runs</h2>{tab}<ul>{links}</ul></section>"
            f"<section><h2>EMG agreement</h2>{_emg_figure(rows) or '<p>No run has EMG.</p>'}</section>")
    text = page(f"physinv batch summary ({len(rows)} runs)", body)
    return atomic_write(target, lambda f: f.write(text.encode("utf-8")))
