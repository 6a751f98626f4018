"""Batch least-squares line fits ``y ~ v + w x`` of many static functions at once.

Used to replace a static nonlinearity that is close to affine in ``x`` over an interval by the
best line in the least-squares sense over equidistant points, together with its R².

>>> import numpy as np
>>> x = np.linspace(0, 1, 5)
>>> fit = fit_lines(x, np.stack([1 + 2 * x, x**2]))
>>> fit.v.round(3).tolist(), fit.w.round(3).tolist(), fit.r2.round(3).tolist()
([1.0, -0.125], [2.0, 1.0], [1.0, 0.92])
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._checks import as_array
from .errors import IdentificationError

__all__ = ["LineFit", "fit_lines", "linearize"]


class LineFit(NamedTuple):
    """Line fits ``y ~ v + w x``: offsets ``v``, slopes ``w`` and ``r2``, each of shape ``(...)``."""

    v: np.ndarray
    w: np.ndarray
    r2: np.ndarray


def fit_lines(x: ArrayLike, y: ArrayLike) -> LineFit:
    """Least-squares lines ``y[..., p] ~ v + w * x[p]`` for many functions at once.

    Parameters
    ----------
    x
        Abscissae, shape ``(P,)`` with ``P >= 2`` distinct values (e.g. ``np.linspace(0, 1, 21)``).
    y
        Function values, shape ``(..., P)``: one function per leading index.

    Returns
    -------
    LineFit
        ``v``, ``w`` and ``r2 = 1 - SS_res / SS_tot``, each of shape ``y.shape[:-1]``. A constant
        function (``SS_tot`` zero up to rounding: below ``(64 eps)^2 P max(1, y^2)``) is fitted
        exactly by a horizontal line and gets ``r2 = 1`` by definition.
    """
    xa = as_array(x, "x")
    if xa.ndim != 1 or xa.size < 2:
        raise IdentificationError(f"x must have shape (P,) with P >= 2; got shape {xa.shape}.")
    if np.ptp(xa) == 0.0:
        raise IdentificationError(
            f"x must hold at least two distinct values; got all equal to {xa[0]:g}."
        )
    ya = as_array(y, "y")
    if ya.shape[-1] != xa.size:
        raise IdentificationError(
            f"y must have shape (..., P) with P = len(x) = {xa.size} on the last axis; "
            f"got shape {ya.shape}."
        )
    xc = xa - xa.mean()
    y_mean = ya.mean(axis=-1)
    w = (ya @ xc) / (xc @ xc)
    v = y_mean - w * xa.mean()
    ss_res = np.sum((ya - (v[..., None] + w[..., None] * xa)) ** 2, axis=-1)
    ss_tot = np.sum((ya - y_mean[..., None]) ** 2, axis=-1)
    scale = np.maximum(1.0, np.max(np.abs(ya), axis=-1)) ** 2
    constant = ss_tot <= (64 * np.finfo(float).eps) ** 2 * xa.size * scale
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = np.where(constant, 1.0, 1.0 - ss_res / np.where(constant, 1.0, ss_tot))
    return LineFit(np.asarray(v), np.asarray(w), np.asarray(r2))


def linearize(
    func: Callable[[float], ArrayLike],
    x_lo: float = 0.0,
    x_hi: float = 1.0,
    n_points: int = 21,
) -> LineFit:
    """Fit lines to ``func`` over ``n_points`` equidistant points of ``[x_lo, x_hi]``.

    ``func(x)`` is called once per point with a float and returns an array of shape ``(...)``
    (e.g. the values of many functions at ``x``); the results are stacked to ``(..., n_points)``
    and passed to :func:`fit_lines`.
    """
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 2:
        raise IdentificationError(f"n_points must be an integer >= 2; got {n_points!r}.")
    if not (np.isfinite(x_lo) and np.isfinite(x_hi) and x_lo < x_hi):
        raise IdentificationError(
            f"x_lo < x_hi must be finite numbers; got x_lo={x_lo!r}, x_hi={x_hi!r}."
        )
    x = np.linspace(float(x_lo), float(x_hi), int(n_points))
    values = [np.asarray(func(float(xi)), dtype=float) for xi in x]
    shapes = {v.shape for v in values}
    if len(shapes) > 1:
        raise IdentificationError(
            f"func must return arrays of one shape at every point; got shapes {sorted(shapes)}."
        )
    return fit_lines(x, np.stack(values, axis=-1))
