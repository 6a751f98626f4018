"""The relaxation's Lagrangian dual at multipliers fitted at Phase II's point: a bound without a solve.

The relaxation (``physinv.certify.relaxation``) minimizes, over v = (z, c) in a box B (the
activations and trapezoidal rates z within ``Relations.z_lo/z_hi``, the actuator controls within
their bounds), a cost that is separable where it is diagonal (``cost.diagonal_cost``:
f(v) = Σ_i P_i v_i² + Q_i v_i + R, P ≥ 0), subject to moment equilibrium A v = τ, the scheme's
rows E z = 0 and linear cuts G z ≥ h (here: the hull edges of every relation at Phase II's point,
``Relaxation.separate``; each is valid, so the set they cut is still an outer approximation).
Weak duality: for any multipliers λ, ν and μ ≥ 0,

    g(λ, ν, μ) = −λᵀτ + μᵀh + R + Σ_i min_{v_i ∈ B_i} [P_i v_i² + (Q_i + s_i) v_i],
    s = Aᵀλ + Eᵀν − Gᵀμ,

is at most f(v) + λᵀ(Av − τ) + νᵀEz − μᵀ(Gz − h) ≤ f(v) at every feasible v of the relaxation, hence
below every feasible point of Phase II: a lower bound (``lower_bound``), exact for every choice of
the multipliers, computed in closed form per coordinate. Rounding in s and in the sums is bounded
and subtracted (``_rounding``).

The multipliers only decide how tight it is. Phase II's point v₂ is feasible for the relaxation;
where it is (near) optimal there, multipliers that make the Lagrangian stationary at v₂ make g
almost f(v₂): g ≥ f(v₂) − Σ_i r_i²/(4 P_i) − Σ μ·slack at v₂, with r = ∇f(v₂) + s the stationarity
residual of the coordinates inside their box. So (λ, ν, μ) are fitted by weighted least squares,
min Σ_free r_i²/(4 P_i), over the equilibrium rows, the scheme's rows and the cuts that v₂ meets to
``ACTIVE`` (one sparse solve of the normal equations); cuts whose fitted μ comes out negative are
dropped, and coordinates at a bound whose residual would pull them inside are added, for up to
``PASSES`` fits. The multipliers have the signs of ``RelaxationSolution`` (cvxpy's: the Lagrangian
adds λ·(A v − τ)), so ``chain_dual.ChainDual.start`` takes them as they are.

Measured (benchmarks/results/certified_gap.json): on the demo legs and gait10dof the same bound as
the relaxation solved by Clarabel (relative gaps 2.7e-6, 1.7e-6) in 10–40 ms wall.
Covered: the costs ``diagonal_cost`` covers (Σ (F/C)², Σ a², Σ c²); others (Σ (F/C)³) return None.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from physinv.certify.cost import diagonal_cost
from physinv.certify.program import NotCovered
from physinv.certify.relaxation import CutPool, Relaxation

__all__ = ["Lagrangian", "LagrangianBound", "lagrangian_bound", "ACTIVE", "PASSES"]

ACTIVE = 1e-4
"""A cut takes part in the fit where Phase II's point meets it to this slack (activation units, ts·ρ);
a cut's multiplier μ costs μ·slack of the bound, so only (near-)active cuts are worth one."""

PASSES = 3
"""Least-squares fits at most (the active sets of cuts and box coordinates revised between them)."""

BOX = 1e-6
"""A coordinate of Phase II's point this close to a bound is at it (its stationarity is not fitted)."""

ASCENT_ITERATIONS = 20
"""Projected gradient steps at most of ``Lagrangian.ascend`` (each one evaluation of g: two sparse
products and a clip)."""

STALL = 5
"""``Lagrangian.ascend`` stops after this many steps without a better bound."""

BOX_TIGHT = 1e-9
"""The second fit's ``box`` where the first leaves more than the gap (measured: the demo legs need 1e-6 —
1e-9 leaves 3.8e-5..6.5e-4 there —, GC5 ss1's saturating muscles fit better with 1e-9)."""

ASCEND_WITHIN = 1e-2
"""``Lagrangian.ascend`` runs only where the fits leave the bound within this fraction of the target:
there a few projected gradient steps certify (the moco3dwalking left leg: 3.0e-3 → 6.7e-4 in two); far
below it (GC5 ss1, He at 60 Hz) the relaxation and the chain dual are the cheaper way up."""

RIDGE = 1e-10
"""Relative ridge on the normal equations' diagonal (dependent rows); rows without a free coordinate get 1."""


@dataclass
class LagrangianBound:
    """g at the fitted multipliers (module docstring); NaN/−inf when the fit leaves the bound unbounded."""

    lower_bound: float
    equilibrium_dual: np.ndarray  # λ, one per equilibrium row (cvxpy's sign)
    extra_dual: np.ndarray  # ν, one per row of ``Relations.E``
    cut_dual: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))  # μ ≥ 0 of every cut
    cuts: int = 0  # how many cuts have a multiplier
    passes: int = 0  # least-squares fits
    wall_s: float = 0.0
    ascent_iterations: int = 0  # projected gradient steps of ``Lagrangian.ascend`` (0: the fit's multipliers)

    @property
    def success(self) -> bool:
        return bool(np.isfinite(self.lower_bound))


def _inner(P: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """argmin of P v² + b v over [lo, hi] per coordinate (±inf where unbounded below)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(P > 0, -b / (2 * np.where(P > 0, P, 1.0)), np.where(b >= 0, lo, hi))
        v = np.where((P == 0) & (b == 0), np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0)), v)
    return np.clip(v, lo, hi)


def _rounding(M: sp.csr_matrix, y: np.ndarray, v: np.ndarray, P: np.ndarray, terms: np.ndarray) -> float:
    """A bound on the rounding error of g: the error of s = Mᵀy (γ·|M|ᵀ|y| per entry, γ = (nnz per
    column + 2)·eps) moves each coordinate's minimum by at most |δs|·(|v*| + |δs|/P); the final sum
    of n terms errs by at most n·eps·Σ|term|."""
    eps = np.finfo(float).eps
    A = abs(M).tocsc()
    nnz = np.diff(A.indptr)
    ds = (nnz + 2) * eps * (A.T @ np.abs(y))
    with np.errstate(divide="ignore", invalid="ignore"):
        extra = np.where(P > 0, ds / np.where(P > 0, P, 1.0), 0.0)
    return float(np.sum(ds * (np.abs(v) + extra)) + (terms.size + 2) * eps * np.sum(np.abs(terms)))


class Lagrangian:
    """g of the relaxation of ``rx`` with the hull edges at the exact point (a [K*J], c [K*A]) as its
    cuts (module docstring). Raises ``NotCovered`` for costs that are not diagonal."""

    def __init__(self, rx: Relaxation, a: np.ndarray, c: np.ndarray) -> None:
        prog, rel, tr = rx.prog, rx.rel, rx.prog.tr
        cost = diagonal_cost(tr)
        if cost is None:
            raise NotCovered("the Lagrangian bound covers costs of squares of a and c only (not Σ (F/C)³)")
        nz, KA, KJ = rel.nz, prog.K * prog.A, prog.K * prog.J
        self.P, self.Q = np.zeros(nz + KA), np.zeros(nz + KA)
        self.P[:KJ], self.Q[:KJ] = cost["a"][0], cost["a"][1]
        self.R = float(np.sum(cost["a"][2]))
        if KA:
            self.P[nz:], self.Q[nz:] = cost["c"][0], cost["c"][1]
            self.R += float(np.sum(cost["c"][2]))
        self.lo = np.concatenate([rel.z_lo, prog.c_lo])
        self.hi = np.concatenate([rel.z_hi, prog.c_hi])
        z = rx.z_of(a)
        self.v = np.clip(np.concatenate([z, np.asarray(c, float)]), self.lo, self.hi)  # the exact point
        # every hull edge at the point, as G v ≥ h (no cut has a c part)
        self.cuts = CutPool()
        self.cuts.add(*rx.separate(z, *rx.full_ranges(), tol=None)[0])
        r, beta, alpha, side = self.cuts.rel, self.cuts.beta, self.cuts.alpha, self.cuts.side
        sgn = np.where(side > 0, 1.0, -1.0)
        G = sp.diags(sgn * rel.ts) @ (rel.Mrho[r] - sp.diags(beta) @ rel.Mx[r])
        self.G = sp.hstack([G, sp.csr_matrix((r.size, KA))], format="csr")
        self.h = sgn * rel.ts * alpha
        m = tr.eq_a.shape[0]
        self.A = sp.hstack([tr.eq_a, sp.csr_matrix((m, nz - KJ))] + ([tr.eq_c] if KA else []), format="csr")
        self.tau = np.asarray(tr.eq_rhs, float)
        self.E = sp.hstack([rel.E, sp.csr_matrix((rel.E.shape[0], KA))], format="csr")

    def value(self, lam: np.ndarray, nu: np.ndarray, mu: np.ndarray, cuts: np.ndarray | None = None) -> float:
        """g(λ, ν, μ) less its rounding bound, valid for any λ, ν and μ ≥ 0 (raises ValueError
        otherwise); ``cuts``: the indices (into ``self.cuts``) μ belongs to (default all). −inf where
        the inner minimum is unbounded."""
        mu = np.asarray(mu, float)
        if np.any(mu < 0) or not np.all(np.isfinite(mu)):
            raise ValueError("the multipliers of the cuts (≥ constraints) must be non-negative")
        rows = np.arange(self.h.size) if cuts is None else np.asarray(cuts, int)
        M = sp.vstack([self.A, self.E, -self.G[rows]], format="csr")
        y = np.concatenate([lam, nu, mu])
        b = self.Q + M.T @ y
        v = _inner(self.P, b, self.lo, self.hi)
        if not np.all(np.isfinite(v)):
            return -np.inf
        terms = np.concatenate([-lam * self.tau, mu * self.h[rows], self.P * v * v + b * v, [self.R]])
        return float(np.sum(terms)) - _rounding(M, y, v, self.P, terms)

    def fit(self, *, active: float = ACTIVE, passes: int = PASSES, box: float = BOX) -> LagrangianBound:
        """The bound at multipliers fitted at the exact point (module docstring); ``box``: how close to
        a bound a coordinate of the point is at it."""
        t0 = time.perf_counter()
        P, lo, hi, v2 = self.P, self.lo, self.hi, self.v
        nA, nE = self.A.shape[0], self.E.shape[0]
        grad = 2 * P * v2 + self.Q
        at_lo, at_hi = v2 <= lo + box, v2 >= hi - box
        fit = ~(at_lo | at_hi)
        use = (self.G @ v2 - self.h) <= active
        pmin = max(float(np.max(P, initial=0.0)), 1.0) * 1e-8  # no quadratic: its stationarity weighs most
        weight = 1.0 / (4 * np.maximum(P, pmin))
        best: LagrangianBound | None = None
        for k in range(passes):
            rows = np.flatnonzero(use)
            M = sp.vstack([self.A, self.E, -self.G[rows]], format="csr")  # s = Mᵀ y
            Mw = M @ sp.diags(np.where(fit, weight, 0.0))
            H = (Mw @ M.T).tocsc()
            d = H.diagonal()
            H = H + sp.diags(RIDGE * d + np.where(d > 0, 0.0, 1.0))
            y = np.asarray(spla.spsolve(H, -(Mw @ grad)), float).ravel()
            lam, nu, mu = y[:nA], y[nA: nA + nE], y[nA + nE:]
            neg = mu < 0
            mu_all = np.zeros(self.h.size)
            mu_all[rows] = np.maximum(mu, 0.0)
            cand = LagrangianBound(self.value(lam, nu, mu_all), lam, nu, mu_all, rows.size, k + 1)
            if best is None or cand.lower_bound > best.lower_bound:
                best = cand
            # revise: drop cuts that want a negative multiplier, fit box coordinates pulled inside
            r_now = grad + M.T @ np.concatenate([lam, nu, mu_all[rows]])
            pulled = ((at_lo & (r_now < 0)) | (at_hi & (r_now > 0))) & ~fit
            if not neg.any() and not pulled.any():
                break
            use[rows[neg]] = False
            fit |= pulled
        assert best is not None
        best.wall_s = time.perf_counter() - t0
        return best

    def ascend(self, start: LagrangianBound, *, stop: float, max_iter: int = ASCENT_ITERATIONS) -> LagrangianBound:
        """g climbed from ``start``'s multipliers over every cut by projected gradient steps (μ ≥ 0 by
        projection) of Barzilai–Borwein length, until it reaches ``stop``, ``max_iter`` steps or
        ``STALL`` steps without a better value. Where every P > 0 the inner minimizer is unique and g
        is differentiable, its gradient the constraint residuals there (Danskin): (A v* − τ, E v*,
        h − G v*). Every iterate's μ is ≥ 0, so each value is a bound; the best one (``value``, with
        the rounding bound) is returned when it beats ``start``'s."""
        t0 = time.perf_counter()
        nA, nE = self.A.shape[0], self.E.shape[0]
        M = sp.vstack([self.A, self.E, -self.G], format="csr")
        MT = M.T.tocsr()
        c0 = np.concatenate([-self.tau, np.zeros(nE), self.h])
        P, Q, lo, hi = self.P, self.Q, self.lo, self.hi
        n_free = nA + nE

        def evaluate(y: np.ndarray) -> tuple[float, np.ndarray]:
            b = Q + MT @ y
            v = _inner(P, b, lo, hi)
            if not np.all(np.isfinite(v)):
                return -np.inf, np.zeros_like(y)
            return float(c0 @ y + self.R + np.sum(P * v * v + b * v)), M @ v + c0

        def project(y: np.ndarray) -> np.ndarray:
            y[n_free:] = np.maximum(y[n_free:], 0.0)
            return y

        y = np.concatenate([start.equilibrium_dual, start.extra_dual, start.cut_dual])
        val, grad = evaluate(y)
        best_val, best_y, stall, it = val, y.copy(), 0, 0
        step = max(stop - val, 1e-12 * abs(stop)) / max(float(grad @ grad), 1e-300)  # Polyak's, toward stop
        for it in range(1, max_iter + 1):
            y_new = project(y + step * grad)
            val_new, grad_new = evaluate(y_new)
            if val_new > best_val:
                best_val, best_y, stall = val_new, y_new.copy(), 0
            else:
                stall += 1
            if best_val >= stop or stall >= STALL or not np.isfinite(val_new):
                break
            s_, d_ = y_new - y, grad_new - grad
            curv = -float(s_ @ d_)
            step = float(s_ @ s_) / curv if curv > 0 else 2 * step
            y, grad = y_new, grad_new
        y = best_y
        out = LagrangianBound(self.value(y[:nA], y[nA:n_free], y[n_free:]), y[:nA], y[nA:n_free], y[n_free:],
                              int(np.count_nonzero(y[n_free:])), start.passes, 0.0, it)
        best = out if out.lower_bound > start.lower_bound else start
        best.wall_s = start.wall_s + time.perf_counter() - t0
        return best


def lagrangian_bound(rx: Relaxation, a: np.ndarray, c: np.ndarray, *, stop: float | None = None,
                     **fit: float) -> LagrangianBound | None:
    """``Lagrangian(rx, a, c).fit(**fit)``, the bound at multipliers fitted at the exact point (a, c);
    where it is below ``stop`` (e.g. the objective less the gap tolerance) a second fit (``BOX_TIGHT``)
    and, within ``ASCEND_WITHIN`` of it, ``ascend`` toward it. None when the cost is not diagonal."""
    t0 = time.perf_counter()
    try:
        lg = Lagrangian(rx, a, c)
    except NotCovered:
        return None
    out = lg.fit(**fit)  # type: ignore[arg-type]
    if stop is not None and not out.lower_bound >= stop:
        other = lg.fit(box=BOX_TIGHT, **fit)  # type: ignore[arg-type]
        out = other if other.lower_bound > out.lower_bound else out
    if stop is not None and stop > out.lower_bound >= stop - ASCEND_WITHIN * abs(stop):
        out = lg.ascend(out, stop=stop)
    out.wall_s = time.perf_counter() - t0
    return out
