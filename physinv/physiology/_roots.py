"""Vectorized, safeguarded scalar root finding on brackets (private helper).

Solves ``f(x) = 0`` elementwise for arrays of independent scalar problems, each with a bracket
``[lo, hi]`` on which ``f`` changes sign. Steps are Newton (when a derivative is given) or
false position with the Illinois modification (secant through the bracket ends, the value at a
stagnant end halved) and fall back to bisection whenever the step leaves the bracket (and, for
Newton, when |f| has not halved in the last iteration), so the bracket is kept, convergence is
guaranteed and normally quadratic (Newton) or superlinear (Illinois).
"""
from __future__ import annotations

from typing import Callable

import numpy as np


def bracketed_root(
    fun: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray | None]],
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    x0: np.ndarray | None = None,
    ftol: float = 1e-14,
    xtol: float = 1e-15,
    maxiter: int = 200,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Root of ``fun`` in ``[lo, hi]`` for every element.

    ``fun(x, active)`` returns ``(f, df)`` evaluated at all elements (``df`` may be None: false
    position is used then); ``active`` is the boolean mask of elements still iterating, which
    ``fun`` may ignore. Returns ``(x, f(x), bracketed)``: ``bracketed`` is False where
    ``f(lo)`` and ``f(hi)`` have the same strict sign (no root guaranteed; x is then the end with
    the smaller |f|).
    """
    lo = np.array(lo, dtype=float, copy=True)
    hi = np.array(hi, dtype=float, copy=True)
    lo, hi = np.broadcast_arrays(lo, hi)
    lo, hi = np.minimum(lo, hi).copy(), np.maximum(lo, hi).copy()
    everything = np.ones(lo.shape, dtype=bool)
    flo, _ = fun(lo, everything)
    fhi, _ = fun(hi, everything)
    flo = np.array(np.broadcast_to(flo, lo.shape), dtype=float)
    fhi = np.array(np.broadcast_to(fhi, lo.shape), dtype=float)

    # Orientation: s * f is <= 0 at lo and >= 0 at hi where bracketed.
    s = np.where(flo <= fhi, 1.0, -1.0)
    glo, ghi = s * flo, s * fhi
    bracketed = (glo <= 0.0) & (ghi >= 0.0)

    if x0 is None:
        x = 0.5 * (lo + hi)
    else:
        x = np.clip(np.broadcast_to(np.asarray(x0, dtype=float), lo.shape), lo, hi).copy()
    # Endpoints that already solve the problem.
    x = np.where(np.abs(flo) <= ftol, lo, x)
    x = np.where(np.abs(fhi) <= ftol, hi, x)
    # Not bracketed: return the better end.
    x = np.where(~bracketed, np.where(np.abs(flo) <= np.abs(fhi), lo, hi), x)

    fx = np.where(x == lo, flo, np.where(x == hi, fhi, np.nan))
    active = bracketed & ~(np.abs(fx) <= ftol)
    fprev = np.full(lo.shape, np.inf)
    last = np.zeros(lo.shape)  # side moved in the previous iteration: -1 lo, +1 hi
    for _ in range(maxiter):
        if not active.any():
            break
        f, df = fun(x, active)
        f = np.array(np.broadcast_to(f, lo.shape), dtype=float)
        fx = np.where(active, f, fx)
        g = s * f
        done = np.abs(f) <= ftol
        move_lo = active & (g < 0.0)
        move_hi = active & (g > 0.0)
        lo = np.where(move_lo, x, lo)
        glo = np.where(move_lo, g, glo)
        hi = np.where(move_hi, x, hi)
        ghi = np.where(move_hi, g, ghi)
        if df is None:  # Illinois: halve the stagnant end's value for the next secant
            ghi = np.where(move_lo & (last < 0), 0.5 * ghi, ghi)
            glo = np.where(move_hi & (last > 0), 0.5 * glo, glo)
            last = np.where(move_lo, -1.0, np.where(move_hi, 1.0, last))
        width = hi - lo
        done |= width <= xtol * np.maximum(1.0, np.abs(x))
        active &= ~done
        if not active.any():
            break
        if df is not None:
            dg = s * np.asarray(df, dtype=float)
            with np.errstate(divide="ignore", invalid="ignore"):
                cand = x - g / dg
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                cand = lo - glo * (hi - lo) / (ghi - glo)
        mid = 0.5 * (lo + hi)
        slow = (np.abs(f) > 0.5 * fprev) if df is not None else np.zeros(lo.shape, dtype=bool)
        fprev = np.where(active, np.abs(f), fprev)
        bad = ~np.isfinite(cand) | (cand <= lo) | (cand >= hi) | slow
        cand = np.where(bad, mid, cand)
        x = np.where(active, cand, x)
    return x, fx, bracketed
