"""Report section of the in-vivo knee-load validation (`physinv.validation.knee_loads`).

`plot_knee_loads` draws the knee contact force of each method against the implant's measurement
over the gait cycle (one panel per trial) with the metrics table under it; `knee_loads_section`
is the HTML section (figure, table, method notes); `write_knee_loads` writes ``STEM.json``,
``STEM.png``, ``STEM_curves.csv`` and ``STEM.html`` (a self-contained page holding the section).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from physinv.report.markup import esc, figure, fmt, page, table

__all__ = ["plot_knee_loads", "knee_loads_section", "write_knee_loads", "metrics_rows"]

_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]
_REFERENCE = "reference_so_jr"
_CHECK = "reference_so_physinv_jr"


def _method_order(record: dict[str, Any]) -> list[str]:
    names = list(dict.fromkeys(m for t in record["trials"].values() for m in t))
    rec = record.get("recommended")
    return ([rec] if rec in names else []) + [m for m in names if m != rec]


def metrics_rows(record: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """(headers, rows) of the metrics table: per method the mean and per-trial RMSE, mean R² and r,
    mean first/second peak errors."""
    trials = list(record["trials"])
    head = ["method", "mean RMSE (BW)"] + [f"RMSE {t}" for t in trials] + ["mean R²", "mean r", "peak 1 err (BW)",
                                                                           "peak 2 err (BW)"]
    rows = []
    for m in _method_order(record):
        mean = record["mean"].get(m) or {}
        tag = " (recommended)" if m == record.get("recommended") else ""
        rows.append([m + tag, fmt(mean.get("rmse_bw"), ".3f")]
                    + [fmt(record["trials"][t].get(m, {}).get("rmse_bw"), ".3f") for t in trials]
                    + [fmt(mean.get("r2"), ".3f"), fmt(mean.get("r"), ".3f"), fmt(mean.get("peak1_err_bw"), "+.2f"),
                       fmt(mean.get("peak2_err_bw"), "+.2f")])
    return head, rows


def plot_knee_loads(record: dict[str, Any]) -> Any:
    """Figure: knee contact force (BW) vs % gait cycle per trial, each method and the measurement; the
    metrics table below."""
    from matplotlib.figure import Figure

    trials = list(record["curves"])
    methods = _method_order(record)
    fig = Figure(figsize=(4.2 * len(trials) + 1.0, 7.6), layout="constrained")
    gs = fig.add_gridspec(2, len(trials), height_ratios=[2.2, 1.0])
    pct = np.linspace(0, 100, 101)
    colors = {m: _COLORS[i % len(_COLORS)] for i, m in enumerate(m for m in methods if m not in (_REFERENCE, _CHECK))}
    ax0 = None
    for i, t in enumerate(trials):
        ax = fig.add_subplot(gs[0, i], sharey=ax0)
        ax0 = ax0 or ax
        c = record["curves"][t]
        ax.plot(pct, c["in_vivo"], color="k", lw=2.6, label="in vivo (eTibia)")
        for m in methods:
            if m not in c or m == _CHECK:
                continue
            if m == _REFERENCE:
                ax.plot(pct, c[m], color="0.45", ls="--", lw=1.6, label="source SO + JR")
                continue
            rec = m == record.get("recommended")
            ax.plot(pct, c[m], color=colors[m], lw=2.2 if rec else 1.2, alpha=1.0 if rec else 0.8,
                    label=m + (" (recommended)" if rec else ""))
        ax.set_title(f"{t}", fontsize=10)
        ax.set_xlabel("gait cycle (%)")
        ax.grid(alpha=0.3)
        if i == 0:
            ax.set_ylabel("knee contact force, total (BW)")
    ax0.legend(fontsize=7, frameon=False, loc="upper right")
    tab_ax = fig.add_subplot(gs[1, :])
    tab_ax.axis("off")
    head, rows = metrics_rows(record)
    widths = [0.26] + [0.74 / (len(head) - 1)] * (len(head) - 1)
    tb = tab_ax.table(cellText=rows, colLabels=head, loc="center", cellLoc="center", colWidths=widths)
    tb.auto_set_font_size(False)
    tb.set_fontsize(7.5)
    tb.scale(1.0, 1.25)
    fig.suptitle("Left knee contact force (walker_knee_l on tibia_l) vs the instrumented implant", fontsize=11)
    return fig


def knee_loads_section(record: dict[str, Any], fig: Any | None = None) -> str:
    """HTML section: figure, metrics table, what each method is, the settings and the data notes."""
    fig = fig if fig is not None else plot_knee_loads(record)
    head, rows = metrics_rows(record)
    meth = record.get("methods", {})
    mrows = [[m, meth.get(m, {}).get("label", ""), meth.get(m, {}).get("processing", "")] for m in _method_order(record)]
    s = record.get("settings", {})
    warn = sorted({w for t in record.get("info", {}).get("trials", {}).values() for w in t.get("warnings", [])
                   if "acts on no body" in w or "<datafile>" in w})
    return (
        "<section id='knee-loads'><h2>Knee contact force vs in vivo</h2>"
        f"<p class='lead'>Total magnitude of the {esc(s.get('joint', ''))} reaction on {esc(s.get('on_body', ''))} "
        f"(expressed in {esc(s.get('expressed_in', ''))}), {esc(s.get('samples', 101))} samples over the gait cycle, "
        f"body weight {fmt(s.get('body_weight_n'), '.2f')} N, kinematics low-pass {fmt(s.get('lowpass_hz'), 'g')} Hz. "
        f"Recommended: <b>{esc(record.get('recommended'))}</b>.</p>"
        + figure(fig, "knee contact force vs in vivo", "Knee contact force of each method and the implant's "
                 "measurement (black); source SO + JR dashed grey.", "fig-knee-loads")
        + table(head, rows, numeric=tuple(range(1, len(head))))
        + "<h3>Methods</h3>" + table(["method", "what", "model processing"], mrows)
        + "<p class='muted'>R² = 1 − Σ(sim − meas)²/Σ(meas − mean)²; peak errors: simulated minus measured maximum "
          "over 0–35 % (first) and 35–65 % (second) of the cycle. Medial/lateral: "
        + esc(s.get("medial_lateral", "")) + ".</p>"
        + ("<details><summary>Data defects handled</summary><ul class='warnings'>"
           + "".join(f"<li>{esc(w)}</li>" for w in warn) + "</ul></details>" if warn else "")
        + "</section>")


def write_knee_loads(record: dict[str, Any], out_dir: str | Path, stem: str = "knee_loads") -> list[Path]:
    """Write STEM.json, STEM.png, STEM_curves.csv and STEM.html into ``out_dir`` (atomically)."""
    import pandas as pd

    from physinv.io.results import write_json
    from physinv.io.sto import atomic_write

    out = Path(out_dir)
    fig = plot_knee_loads(record)
    files = [write_json(out / f"{stem}.json", record),
             atomic_write(out / f"{stem}.png", lambda f: fig.savefig(f, format="png", dpi=110))]
    cols = {"percent_gait_cycle": np.arange(101)}
    for t, c in record["curves"].items():
        for m, y in c.items():
            cols[f"{t}_{m}_BW"] = np.asarray(y, float)
    text = pd.DataFrame(cols).to_csv(index=False, float_format="%.6g")
    files.append(atomic_write(out / f"{stem}_curves.csv", lambda f: f.write(text.encode())))
    html = page("physinv — knee contact force vs in vivo", knee_loads_section(record, fig))
    files.append(atomic_write(out / f"{stem}.html", lambda f: f.write(html.encode())))
    return files
