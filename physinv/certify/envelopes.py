"""Rigorous bounds on the activation rate over the excitation range, and their convex envelopes.

Every discretization of the activation dynamics in ``physinv.physiology.discretization`` reads, at
each step, ρ = R(x, u): a rate ρ (1/s, a linear expression of the activations) equals a known
function R of one activation-like quantity x ∈ [0, 1] and one excitation u ∈ [u_lo, u_hi]
(``physinv.certify.relaxation`` says which x, ρ and R each scheme has). Where nothing else depends
on u, the set of rates a step can take at x is the interval

    [Rlo(x), Rhi(x)],   Rlo(x) = min_u R(x, u),   Rhi(x) = max_u R(x, u)

(R is continuous, so its image of the excitation interval is an interval). :class:`RateBounds`
encloses it between two piecewise-linear functions of x on a grid, and its convex envelopes give
the linear cuts of the relaxation.

Validity (why no point of the exact set is cut off). On a grid x_0 < … < x_n, u_0 < … < u_m, let Q
be the bilinear interpolant of R on a cell C = [x_i, x_i+1] × [u_j, u_j+1] (widths δx, δu). For a
C² function, linear interpolation in one variable errs by at most δ²/8 · max|∂²R| along it, and
the bilinear interpolant is the composition of two such interpolations (the second one of an
interpolant whose second derivative is itself an interpolant of ∂²R/∂u², so bounded by the same
maximum), hence on C

    |R − Q| ≤ m_C = δx²/8 · max_C |R_xx| + δu²/8 · max_C |R_uu|.

The maxima come from :class:`physinv.certify.intervals.Jet` (interval arithmetic over each block
of cells, through the model's own ``rate``). For (x, u) ∈ C with x = (1 − t) x_i + t x_i+1,
Q(x, u) = (1 − t) Q(x_i, u) + t Q(x_i+1, u) and Q(x_i, u) ≥ min(R(x_i, u_j), R(x_i, u_j+1)), so

    R(x, u) ≥ (1 − t)(min_j' R(x_i, ·) − m_C) + t (min_j' R(x_i+1, ·) − m_C) ≥ (1 − t) L_i + t L_i+1,

with L_i the minimum, over the cells C touching x_i, of the smaller u-vertex value at x_i minus m_C.
So R(x, u) ≥ PL[L](x), the piecewise-linear interpolant of the L_i, for every x and u in the box;
likewise R ≤ PL[U] with maxima and + m_C. L and U are padded by 1e-9·(1 + max |R|) against
rounding (``intervals``' arithmetic rounds to nearest). Any line below PL[L] on [x_a, x_b] is
therefore below every rate the exact dynamics allow there: the edges of the lower convex hull
of the points (x_i, L_i) (``cuts``) are such lines, and together they are the tightest convex
bound this grid gives. The same holds above with the upper concave hull of (x_i, U_i).

Restricted to a sub-range [x_a, x_b] of grid points (a branch of ``branch_and_bound``), the hull
of the points inside it bounds the rates for x in that range only, so a cut from it comes with the
bound x ∈ [x_a, x_b].
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from physinv.certify.intervals import jet_variables
from physinv.physiology import discretization

__all__ = ["RateBounds", "rate_function", "rate_bounds", "lower_hull", "upper_hull"]

PAD = 1e-9
"""Relative pad of the bounds against floating-point rounding (their errors are ~1e-15)."""

X_POINTS = 2001
"""Uniform grid points in x over [0, 1] (δx = 5e-4): the DeGrooteFregly rate's curvature near x = 0
(|R_xx| ≈ 1.7e3 /s) then costs a margin of ~5e-5 /s."""

X_GRADED = 2500
"""Further grid points in x, geometric over [1e-5, 0.25] (cells 0.4 % of x wide): activations are mostly
small, and ``chain_dual``'s cells should be narrow relative to the activation they hold."""

U_POINTS = 401
"""Grid points in u (δu = 2.5e-3 over [0, 1]): the He rate (R_uu = 2(1/τa − 1/τd) = 152 /s at
11/68 ms) then costs a margin of ~1.2e-4 /s, 2e-6 in activation over a 60 Hz step."""

BLOCK = 8
"""Cells per side of the blocks over which one Jet bounds the second derivatives (coarser blocks
only enlarge the maxima, never invalidate them)."""


def rate_function(model: Any, scheme: str, ts: float) -> Callable[[Any, Any], Any]:
    """R(x, u) (1/s) of ``scheme``: the model's rate for backward Euler, the trapezoidal rule and the
    midpoint rule; (a1 − a0)/ts of the exact zero-order-hold step (a0 = x, u held) for exact_zoh.
    Works on numpy arrays and on :class:`~physinv.certify.intervals.Jet` s."""
    if scheme not in discretization.SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}")
    if scheme == "exact_zoh":
        return lambda x, u: (model.exact_zoh_step(x, u, ts) - x) / ts
    return model.rate


@dataclass(frozen=True, eq=False)
class RateBounds:
    """PL[lower](x) ≤ R(x, u) ≤ PL[upper](x) for x ∈ [x[0], x[-1]], u ∈ [u_lo, u_hi] (module docstring)."""

    x: np.ndarray  # [n] grid in x
    lower: np.ndarray  # [n] L_i (1/s)
    upper: np.ndarray  # [n] U_i (1/s)
    u_lo: float
    u_hi: float
    margin_max: float  # the largest cell margin m_C (1/s), for reports
    hull_cache: dict = field(default_factory=dict, repr=False)  # (i0, i1) -> hull vertices

    def refined(self, width: float) -> "RateBounds":
        """The same bounds on a finer grid: every cell wider than ``width`` split into equal sub-cells
        no wider than it, L and U linearly interpolated. PL[L] and PL[U] are unchanged (the old points
        are kept and the functions were linear between them), so the bounds stay valid; only
        ``chain_dual``'s cells get narrower (its transitions allow up to a cell of slack per step)."""
        n_sub = np.maximum(np.ceil(np.diff(self.x) / width).astype(int), 1)
        cell = np.append(np.repeat(np.arange(n_sub.size), n_sub), n_sub.size - 1)  # each new point's old cell
        first = np.repeat(np.cumsum(n_sub) - n_sub, n_sub)  # index of that cell's first new point
        t = np.append((np.arange(first.size) - first) / np.repeat(n_sub, n_sub), 1.0)
        x = self.x[cell] + t * (self.x[cell + 1] - self.x[cell])
        lower = self.lower[cell] + t * (self.lower[cell + 1] - self.lower[cell])
        upper = self.upper[cell] + t * (self.upper[cell + 1] - self.upper[cell])
        return RateBounds(x, lower, upper, self.u_lo, self.u_hi, self.margin_max)

    def index(self, x: np.ndarray, side: str = "below") -> np.ndarray:
        """Grid index at or below (``side`` "below") or at or above ("above") each x."""
        i = np.searchsorted(self.x, np.asarray(x, float), side="right") - 1 if side == "below" else \
            np.searchsorted(self.x, np.asarray(x, float), side="left")
        return np.clip(i, 0, self.x.size - 1)

    def envelope_pieces(self, i0: int, i1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y) of the vertices of the lower convex hull of L and of the upper concave hull of U
        over the grid points i0..i1: lower_x, lower_y, upper_x, upper_y."""
        return _hulls(self, int(i0), int(i1))

    def cuts(self, i0: int, i1: int) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """The lines (slope β, intercept α) of the hull edges over grid points i0..i1:
        ρ ≥ α + β x (lower) and ρ ≤ α + β x (upper), valid for x ∈ [x[i0], x[i1]]."""
        lx, ly, ux, uy = self.envelope_pieces(i0, i1)
        return _lines(lx, ly), _lines(ux, uy)


def _lines(hx: np.ndarray, hy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if hx.size < 2:  # a single point: the constant line
        return np.zeros(1), hy[:1].copy()
    beta = np.diff(hy) / np.diff(hx)
    return beta, hy[:-1] - beta * hx[:-1]


def lower_hull(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the vertices of the lower convex hull of points with increasing x (monotone chain)."""
    keep: list[int] = []
    for i in range(x.size):
        while len(keep) >= 2:
            o, a = keep[-2], keep[-1]
            # drop a if it lies on or above the segment o–i
            if (x[a] - x[o]) * (y[i] - y[o]) - (y[a] - y[o]) * (x[i] - x[o]) <= 0:
                keep.pop()
            else:
                break
        keep.append(i)
    return np.asarray(keep, int)


def upper_hull(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the vertices of the upper concave hull (points with increasing x)."""
    return lower_hull(x, -y)


def _hulls(rb: RateBounds, i0: int, i1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    cache, key = rb.hull_cache, (i0, i1)
    if key not in cache:
        xs = rb.x[i0: i1 + 1]
        lo, hi = rb.lower[i0: i1 + 1], rb.upper[i0: i1 + 1]
        li, ui = lower_hull(xs, lo), upper_hull(xs, hi)
        cache[key] = (xs[li], lo[li], xs[ui], hi[ui])
    return cache[key]


def x_grid(x_points: int = X_POINTS, x_graded: int = X_GRADED) -> np.ndarray:
    """The x grid over [0, 1]: ``x_points`` uniform points and ``x_graded`` geometric ones in [1e-5, 0.25]."""
    parts = [np.linspace(0.0, 1.0, x_points)] + ([np.geomspace(1e-5, 0.25, x_graded)] if x_graded else [])
    x = np.unique(np.concatenate(parts))
    return x[np.concatenate([[True], np.diff(x) > 1e-12])]


def rate_bounds(model: Any, scheme: str, ts: float, u_lo: float, u_hi: float, *, x_points: int = X_POINTS,
                u_points: int = U_POINTS, x_graded: int = X_GRADED) -> RateBounds:
    """:class:`RateBounds` of one muscle's ``model`` (scalar parameters) under ``scheme`` at sample
    period ``ts`` (s), excitations in [u_lo, u_hi], x ∈ [0, 1] (``x_grid``). Cached per (model, scheme,
    ts, range, grid) in the process and on disk (``physinv.cache``, namespace ``certify_rate_bounds``):
    the disk key names the sha256 of the source files the bounds are derived from (this module,
    ``intervals``, the model's module and its bases, ``discretization``, ``physiology.backend``), so an edit of any of them
    recomputes them rather than reusing bounds of other equations."""
    key = (type(model).__name__, repr(model.to_dict()), scheme, float(ts), float(u_lo), float(u_hi),
           int(x_points), int(u_points), int(x_graded))
    if key not in _CACHE:
        import physinv
        from physinv.cache import cached

        disk_key = {"model": key[0], "parameters": key[1], "scheme": scheme, "ts_s": key[3], "u_lo": key[4],
                    "u_hi": key[5], "x_points": key[6], "u_points": key[7], "x_graded": key[8],
                    "block": BLOCK, "pad": PAD, "sources": _source_digest(model), "physinv": physinv.__version__}
        _CACHE[key] = cached("certify_rate_bounds", disk_key, lambda: _compute(
            model, scheme, float(ts), float(u_lo), float(u_hi), x_grid(x_points, x_graded), int(u_points)))
    return _CACHE[key]


_CACHE: dict[tuple, RateBounds] = {}


def _source_digest(model: Any) -> str:
    """sha256 of the source files the rate bounds of ``model`` are derived from."""
    import hashlib
    import inspect
    import sys

    from physinv.certify import intervals
    from physinv.physiology import backend

    files = {inspect.getsourcefile(m) for m in (sys.modules[__name__], intervals, discretization, backend)}
    files |= {inspect.getsourcefile(c) for c in type(model).__mro__ if c.__module__.startswith("physinv.")}
    h = hashlib.sha256()
    for f in sorted(str(f) for f in files if f):
        with open(f, "rb") as fh:
            h.update(fh.read())
    return h.hexdigest()


def _compute(model: Any, scheme: str, ts: float, u_lo: float, u_hi: float, x: np.ndarray, nu: int) -> RateBounds:
    R = rate_function(model, scheme, ts)
    nx = x.size
    u = np.linspace(u_lo, u_hi, nu) if u_hi > u_lo else np.array([u_lo, u_lo])
    V = np.asarray(R(x[:, None], u[None, :]), float)  # [nx, nu]
    # second-derivative maxima per block of BLOCK x BLOCK cells
    xb = np.append(x[:-1:BLOCK], x[-1])
    ub = np.append(u[:-1:BLOCK], u[-1])
    X, U = jet_variables(xb[:-1, None], xb[1:, None], ub[None, :-1], ub[None, 1:])
    jet = R(X, U)
    sxx, suu = jet.xx.magnitude(), jet.uu.magnitude()  # [bx, bu]
    ci, cj = np.arange(nx - 1) // BLOCK, np.arange(u.size - 1) // BLOCK
    dx, du = np.diff(x), np.diff(u)
    m = dx[:, None] ** 2 / 8 * sxx[ci][:, cj] + du[None, :] ** 2 / 8 * suu[ci][:, cj]  # [nx-1, nu-1]
    vmin = np.minimum(V[:, :-1], V[:, 1:])  # [nx, nu-1] smaller u-vertex value at each x_i
    vmax = np.maximum(V[:, :-1], V[:, 1:])
    left_lo, right_lo = (vmin[:-1] - m).min(axis=1), (vmin[1:] - m).min(axis=1)  # per x-cell
    left_hi, right_hi = (vmax[:-1] + m).max(axis=1), (vmax[1:] + m).max(axis=1)
    lower = np.minimum(np.append(left_lo, np.inf), np.insert(right_lo, 0, np.inf))
    upper = np.maximum(np.append(left_hi, -np.inf), np.insert(right_hi, 0, -np.inf))
    pad = PAD * (1.0 + float(np.max(np.abs(V))))
    out = RateBounds(x, lower - pad, upper + pad, u_lo, u_hi, float(m.max()))
    out.envelope_pieces(0, x.size - 1)  # the full range's hulls, stored with the bounds
    return out
