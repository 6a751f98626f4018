"""Phase I's convex surrogate of the metabolic rate (in the spirit of [P08] §5 and seed 002).

With rigid tendons the fiber length and velocity are data, so every metabolic model here is, per
sample and muscle, a function of (u, a) alone built from

* affine pieces: contractile work ``−F_act v = −a F_max fL fV v`` and Bhargava's shortening heat
  ``0.25 F_fiber max(−v, 0)`` (affine in a); positive work (Umberger 2010) is a max of affine
  functions and hence convex;
* ``A = max(u, (u + a)/2)`` (convex), ``A²`` and ``A`` times nonnegative data (convex);
* the floors (total power ≥ 0, heat ≥ 1 W/kg): maxima of convex functions; the total-power floor
  is rewritten as ``heat = max(heat, −work)`` (the same value, and convex);
* nonconvex one-dimensional parts, replaced by their global least-squares fit over [0, 1]
  (``identification.fit_lines`` for lines): Umberger's ``A^0.6`` by a line in A, Bhargava's
  ``sin(πu/2)`` by a line in u and ``1 − cos(πu/2)`` by a quadratic in u (convex). Bhargava's
  recruitment in ``umberger2003`` is replaced by the fixed slow-twitch ratio.

Umberger's surrogate is a QP in (u, a, A) (:func:`surrogate_program`); Bhargava's and
``umberger2003``'s keep maxima of quadratics (second-order cones). The same expression is written
once for cvxpy (Phase I) and numpy (R² of the surrogate against
the exact rate at any point, e.g. the Phase II optimum): :func:`surrogate_rate`.
"""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import cvxpy as cp
import numpy as np

from identification import fit_lines
from physinv.objective import MetabolicTerm
from physinv.physiology.metabolic import MIN_HEAT_RATE

GRID = np.linspace(0.0, 1.0, 101)
"""Abscissae of the global least-squares fits over [0, 1]."""

_CVX = SimpleNamespace(maximum=cp.maximum, square=cp.square, mul=cp.multiply)
_NP = SimpleNamespace(maximum=np.maximum, square=lambda x: np.square(np.maximum(x, 0.0)), mul=np.multiply)


def _r2(y: np.ndarray, fit: np.ndarray) -> float:
    return float(1.0 - np.sum((y - fit) ** 2) / np.sum((y - y.mean()) ** 2))


def fits() -> dict[str, dict[str, Any]]:
    """The global fits over [0, 1]: coefficients (ascending powers) and R² of each nonconvex part."""
    g = fit_lines(GRID, GRID**0.6)
    s = fit_lines(GRID, np.sin(0.5 * np.pi * GRID))
    V = np.vander(GRID, 3, increasing=True)
    yc = 1.0 - np.cos(0.5 * np.pi * GRID)
    c = np.linalg.lstsq(V, yc, rcond=None)[0]
    return {
        "A^0.6": {"coefficients": [float(g.v), float(g.w)], "r2": float(g.r2)},
        "sin(pi u/2)": {"coefficients": [float(s.v), float(s.w)], "r2": float(s.r2)},
        "1-cos(pi u/2)": {"coefficients": [float(x) for x in c], "r2": _r2(yc, V @ c)},
    }


def surrogate_program(term: MetabolicTerm, u: cp.Expression, a: cp.Expression) -> tuple[cp.Expression, list]:
    """(flat [K*J] surrogate metabolic power, constraints) for Phase I.

    Umberger's A = max(u, (u + a)/2) becomes a variable with A ≥ u, A ≥ (u + a)/2 (the cost
    increases with A, so A takes the max at the optimum): the program stays a QP.
    """
    if term.options["model"] != "umberger":
        return surrogate_rate(term, u, a), []
    A = cp.Variable(u.shape[0], name="metabolic_A")
    return surrogate_rate(term, u, a, A), [A >= u, A >= 0.5 * (u + a)]


def surrogate_rate(term: MetabolicTerm, u: Any, a: Any, A: Any = None) -> Any:
    """Flat [K*J] surrogate metabolic power (W) of flat sample-major u, a (cvxpy or numpy); ``A``
    (cvxpy) replaces Umberger's max(u, (u + a)/2), see :func:`surrogate_program`."""
    lib = _CVX if isinstance(u, cp.Expression) or isinstance(a, cp.Expression) else _NP
    if lib is _NP:
        u, a = np.ravel(u), np.ravel(a)
    fd, p = term.fiber, term.params
    K, J = fd.fmax.shape
    flat = lambda x: np.ravel(np.broadcast_to(x, (K, J)))  # noqa: E731
    mass, r = flat(p.mass), flat(p.slow_twitch_ratio)
    nfl, v, fl, fv, lopt, vmax = (flat(getattr(fd, k)) for k in ("norm_length", "velocity", "active_fl", "fv", "lopt", "vmax"))
    f_iso = flat(fd.fmax) * fl * fv  # active fiber force at a = 1 (N)
    opts = term.options
    F = fits()
    if opts["model"] == "umberger":
        S, version = 1.5, opts["version"]
        vn = v / lopt
        longer = nfl > 1.0
        h = S * (128.0 * (1.0 - r) + 25.0) * np.where(longer, 0.4 + 0.6 * fl, 1.0)
        g0, g1 = F["A^0.6"]["coefficients"]
        sh = np.maximum(-vn, 0.0)
        alpha_st, alpha_ft = 100.0 / (vmax / 2.5), 153.0 / vmax
        len_s = np.where(longer, fl, 1.0)
        conc = S * (np.minimum(alpha_st * sh, 100.0) * r + alpha_ft * sh * (1.0 - r)) * len_s
        ecc = S * (4.0 if version == 2003 else 0.3) * alpha_st * np.maximum(vn, 0.0) * len_s
        if A is None:
            A = lib.maximum(u, 0.5 * (u + a))
        heat = h * g0 + lib.mul(h * g1 + ecc, A) + lib.mul(conc, lib.square(A))  # W/kg
        if version == 2003:
            work = lib.mul(-f_iso * v / mass, a)
            heat = lib.maximum(heat, -work)  # total power >= 0 (shortening heat raised)
        else:
            work = lib.mul(f_iso * np.maximum(-v, 0.0) / mass, a)
        # The 1 W/kg floor of the heat rate is inactive in the surrogate: the fitted line of A^0.6
        # has intercept g0 ≈ 0.19, so heat ≥ 1.5·25·0.4·g0 ≈ 2.8 W/kg everywhere (kept out: it
        # would turn the QP into a second-order cone program).
        return lib.mul(mass, heat + work)
    s0, s1 = F["sin(pi u/2)"]["coefficients"]
    c0, c1, c2 = F["1-cos(pi u/2)"]["coefficients"]
    L = np.interp(nfl, (0.0, 0.5, 1.0, 1.5, 10.0), (0.5, 0.5, 1.0, 0.0, 0.0))
    cs, cf = mass * r * (40.0 + 74.0 * L), mass * (1.0 - r) * (133.0 + 111.0 * L)
    shorten = np.maximum(-v, 0.0)
    heat = cs * s0 + cf * c0 + lib.mul(cs * s1 + cf * c1, u) + lib.mul(cf * c2, lib.square(u))
    heat = heat + 0.25 * (lib.mul(f_iso * shorten, a) + flat(fd.passive_force) * shorten)
    work = lib.mul(-f_iso * v, a)
    heat = lib.maximum(heat, -work)  # forbid negative total power
    heat = lib.maximum(heat, MIN_HEAT_RATE * mass)
    return heat + work


def surrogate_r2(term: MetabolicTerm, u: np.ndarray, a: np.ndarray) -> float:
    """R² of the surrogate against the exact (smoothed) rate at (u, a) over all samples and muscles."""
    K, J = term.fiber.fmax.shape
    exact = np.ravel(term.rate(np.reshape(u, (K, J)), np.reshape(a, (K, J))))
    return _r2(exact, surrogate_rate(term, u, a))
