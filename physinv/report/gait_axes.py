"""Matplotlib helpers shared by every gait plot: new figures, stance shading, event lines.

Every gait plot marks the reference side's stance (shaded) and swing (white), its heel strikes
(solid lines) and toe offs (dashed), and the other foot's events (dotted, lighter), on the
:class:`~physinv.analysis.gait.GaitTimeline` axis (% of gait cycle, or time for partial cycles).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from physinv.analysis.gait import GaitTimeline

STANCE_COLOR = "0.90"
EVENT_COLOR = "0.35"
SIDE_NAMES = {"r": "R", "l": "L"}


def new_figure(fig: Any, figsize: tuple[float, float]) -> Any:
    """``fig`` resized to ``figsize`` (inches), or a new pyplot figure when ``fig`` is None
    (the report passes ``matplotlib.figure.Figure`` objects and never touches pyplot)."""
    if fig is None:
        import matplotlib.pyplot as plt

        return plt.figure(figsize=figsize, layout="constrained")
    fig.set_size_inches(*figsize)
    fig.set_layout_engine("constrained")
    return fig


def grid(fig: Any, n: int, ncols: int, sharex: bool = True) -> list[Any]:
    """``n`` axes on a grid of ``ncols`` columns (unused cells removed)."""
    nrows = int(np.ceil(n / ncols))
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.remove()
    return list(axes[:n])


def decorate(ax: Any, tl: GaitTimeline, *, labels: bool = True, xlabel: bool = True) -> None:
    """Stance shading, event lines (and their labels on top when ``labels``), x-limits and label."""
    for a, b in tl.stance_spans():
        ax.axvspan(a, b, color=STANCE_COLOR, zorder=0, lw=0)
    trans = ax.get_xaxis_transform()
    for x, name, side in tl.event_marks():
        ref = side == tl.side
        ax.axvline(x, color=EVENT_COLOR if ref else "0.6", lw=0.9 if ref else 0.7,
                   ls="-" if name == "HS" else ("--" if ref else ":"), zorder=1)
        if labels:
            ax.text(x, 0.985 if ref else 0.015, f"{name} {SIDE_NAMES.get(side, side)}", transform=trans, rotation=90,
                    ha="center", va="top" if ref else "bottom", fontsize=6.5, color=EVENT_COLOR if ref else "0.45",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8}, zorder=6)
    ax.set_xlim(*tl.xlim)
    if xlabel:
        ax.set_xlabel(tl.xlabel)


def masked(tl: GaitTimeline, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, values) restricted to the timeline's window."""
    return tl.x[tl.mask], np.asarray(values)[tl.mask]


def caption(tl: GaitTimeline) -> str:
    """What the x-axis and the shading mean, for figure captions."""
    side = tl.side_label
    legend = (f" Solid lines: heel strikes (HS), dashed: toe offs (TO) of the {side} foot; dotted: the other foot."
              if tl.side else "")
    return tl.note[0].upper() + tl.note[1:] + "." + legend
