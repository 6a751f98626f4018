"""What a solution of Hatze's two-control model does with recruitment and stimulation rate.

Hatze (1977, J. Biomech. 10:799, "Discussion and conclusion") claims that a minimum-energy criterion
explains the pattern of rate coding and motor-unit recruitment seen in isometric contractions
(Milner-Brown et al. 1973: recruitment first, rate coding on top), and that maximum effort needs
bang-bang stimulation rates. physinv's ``hatze2`` activation (:class:`~physinv.physiology.hatze.
HatzeTwoControlActivation`) has both controls as decision variables of Phase II: the rate nu drives
the calcium gamma, the recruitment r scales the active state, a = q0 + r (q(gamma, l) - q0).
:func:`two_controls` solves a problem with it and :func:`summary` measures how r and nu share the
work: their levels and saturation where the muscle is active, their rank correlation with the
muscle's force, their means by force level, which of the two saturates first as the force rises,
recruitment while the force rises vs falls, and how bang-bang the rate is.
"""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["two_controls", "summary", "ACTIVE", "SATURATED", "FORCE_BINS"]

ACTIVE = 0.05
"""A muscle is active at a sample where its activation exceeds this."""
SATURATED = 0.99
"""A control is saturated above this (and off, for the bang-bang fraction, below 1 - SATURATED)."""
FORCE_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
"""Force levels (the muscle's force over its peak) of the means by force."""


def two_controls(problem: Any, settings: Any) -> dict[str, np.ndarray]:
    """Recruitment ``r``, rate ``nu`` (the excitation), activation ``a`` and force ``F`` (N), [K, J], of
    Phase II's optimum of every block of ``problem`` with ``settings`` (``activation="hatze2"``), and
    ``time`` [K]; the blocks' muscle columns put back in the problem's order. Raises
    :class:`~physinv.errors.PhysinvInputError` for another activation model and :class:`RuntimeError`
    where a block's Phase I or II does not succeed (a failed solve has no split to measure)."""
    from physinv.errors import PhysinvInputError
    from physinv.solver.prepare import prepare

    if settings.activation != "hatze2":
        raise PhysinvInputError(f"two_controls needs activation 'hatze2' (recruitment and rate), got "
                                f"{settings.activation!r}")
    K, J = problem.n_samples, problem.n_muscles
    out = {k: np.full((K, J), np.nan) for k in ("r", "nu", "a", "F")}
    for blk in prepare(problem, settings).blocks:
        ph1 = blk.phase1().solve()
        sol = blk.phase2().solve(ph1.a, ph1.u, ph1.c, ft0=ph1["ft"]) if ph1.report.success else None
        if sol is None or not sol.report.success:
            report = ph1.report if sol is None else sol.report
            raise RuntimeError(f"block {blk.label}: {report.status.value} ({report.message})")
        cols = np.asarray(blk.block.muscle_index)
        Kb, Jb = blk.problem.n_samples, cols.size
        for key, value in (("r", sol["r"]), ("nu", sol.u), ("a", sol.a), ("F", sol.force)):
            out[key][:, cols] = np.reshape(value, (Kb, Jb))
    out["time"] = np.asarray(problem.time, float)
    return out


def _saturation_level(force: np.ndarray, control: np.ndarray) -> float:
    """The lowest force (over the peak) at which ``control`` is saturated; NaN if it never is."""
    hit = control >= SATURATED
    return float(force[hit].min()) if hit.any() else float("nan")


def summary(r: np.ndarray, nu: np.ndarray, a: np.ndarray, force: np.ndarray, time: np.ndarray,
            names: list[str] | None = None) -> dict[str, Any]:
    """How recruitment ``r`` and rate ``nu`` share the work, arrays [K, J] with the activation ``a``,
    the force ``force`` (N) and ``time`` [K] (s). JSON-able:

    * ``active_fraction``: of all (sample, muscle) pairs, a > ``ACTIVE``;
    * ``recruitment``/``rate``: median, 10th percentile and saturated fraction (> ``SATURATED``) where
      active; ``rate["bang_bang_fraction"]``: of all samples, nu < 1 - SATURATED or nu > SATURATED;
    * ``spearman_with_force``: per control, the median over muscles (active at >= 5 samples) of the rank
      correlation of the control with the muscle's force over its active samples;
    * ``by_force``: per force level (force over the muscle's peak, ``FORCE_BINS``), the mean r and nu
      and the number of active samples;
    * ``first_to_saturate``: per muscle that saturates either control, which does so at the lower force
      (counts ``rate``, ``recruitment``, ``both`` at the same force, ``neither``), and the median force
      level (over the peak) at which each first saturates;
    * ``recruitment_rising_vs_falling``: mean r where active while the force rises / falls;
    * ``per_muscle`` (with ``names``): each active muscle's median r and nu where active."""
    from scipy.stats import spearmanr

    r, nu, a, force = (np.asarray(x, float) for x in (r, nu, a, force))
    active = a > ACTIVE
    peak = np.maximum(np.abs(force).max(axis=0), 1e-12)
    level = force / peak
    rising = np.gradient(force, np.asarray(time, float), axis=0) > 0
    stats = lambda x: ({"median_active": float(np.median(x[active])),  # noqa: E731
                        "p10_active": float(np.percentile(x[active], 10)),
                        "saturated_fraction_active": float(np.mean(x[active] > SATURATED))}
                       if active.any() else {})
    rho: dict[str, list[float]] = {"recruitment": [], "rate": []}
    first = {"rate": 0, "recruitment": 0, "both": 0, "neither": 0}
    levels: dict[str, list[float]] = {"rate": [], "recruitment": []}
    per_muscle: dict[str, Any] = {}
    for j in range(a.shape[1]):
        act = active[:, j]
        if act.sum() >= 5:
            for key, x in (("recruitment", r), ("rate", nu)):
                if np.ptp(x[act, j]) > 1e-9 and np.ptp(level[act, j]) > 1e-9:
                    rho[key].append(float(spearmanr(x[act, j], level[act, j])[0]))
        if act.any() and names is not None:
            per_muscle[names[j]] = {"recruitment_median": float(np.median(r[act, j])),
                                    "rate_median": float(np.median(nu[act, j]))}
        lr, ln = _saturation_level(level[act, j], r[act, j]), _saturation_level(level[act, j], nu[act, j])
        if np.isnan(lr) and np.isnan(ln):
            first["neither"] += 1
            continue
        levels["recruitment"] += [] if np.isnan(lr) else [lr]
        levels["rate"] += [] if np.isnan(ln) else [ln]
        if np.isnan(lr) or ln < lr - 1e-6:
            first["rate"] += 1
        elif np.isnan(ln) or lr < ln - 1e-6:
            first["recruitment"] += 1
        else:
            first["both"] += 1
    bins = []
    for lo, hi in zip(FORCE_BINS[:-1], FORCE_BINS[1:]):
        sel = active & (level > lo) & (level <= hi)
        bins.append({"force_over_peak": [lo, hi], "samples": int(sel.sum()),
                     "recruitment_mean": float(r[sel].mean()) if sel.any() else None,
                     "rate_mean": float(nu[sel].mean()) if sel.any() else None})
    med = lambda xs: float(np.median(xs)) if xs else None  # noqa: E731
    out: dict[str, Any] = {
        "active_threshold": ACTIVE, "saturated_above": SATURATED,
        "active_fraction": float(active.mean()),
        "recruitment": stats(r),
        "rate": {**stats(nu), "bang_bang_fraction": float(np.mean((nu < 1 - SATURATED) | (nu > SATURATED)))},
        "spearman_with_force": {k: med(v) for k, v in rho.items()},
        "muscles_correlated": {k: len(v) for k, v in rho.items()},
        "by_force": bins,
        "first_to_saturate": {**first, "force_over_peak_median": {k: med(v) for k, v in levels.items()}},
        "recruitment_rising_vs_falling": [float(r[active & rising].mean()) if (active & rising).any() else None,
                                          float(r[active & ~rising].mean()) if (active & ~rising).any() else None],
    }
    if names is not None:
        out["per_muscle"] = per_muscle
    return out
