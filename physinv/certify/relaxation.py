"""A convex relaxation of a block's Phase II program: its optimum is a lower bound on every local optimum.

Phase II (``physinv.certify.program.ExactProgram``) minimizes a convex cost of the activations a
and actuator controls c subject to linear moment equilibrium, bounds, an initial condition and the
discretized activation dynamics, the only nonconvex part. Each scheme's dynamics row, for muscle j,
reads "a rate ρ equals R_j(x, u)" (``physinv.certify.envelopes.rate_function``):

=================  ========================================  ===================  =================
scheme             ρ (linear in a, or an extra variable)     x                    u
=================  ========================================  ===================  =================
backward_euler     (a(k) − a(k−1))/ts, k ≥ 1                 a(k)                 u(k)
trapezoidal        ρ(k), with a(k+1) − a(k) = ts/2 (ρ(k) + ρ(k+1))  a(k)          u(k)
midpoint           (a(k+1) − a(k))/ts                        (a(k) + a(k+1))/2    u(k)
exact_zoh          (a(k+1) − a(k))/ts                        a(k)                 u(k)
=================  ========================================  ===================  =================

In each, every excitation u(k) of a muscle enters exactly one such relation (and its bounds; the
held schemes' last excitation is held, which asks nothing more), and the cost does not depend on u
(``exact_program`` refuses costs that do). So u can be projected out exactly: a point (a, c) is
feasible for Phase II iff equilibrium, bounds and initial condition hold and every relation has
ρ ∈ [min_u R(x, u), max_u R(x, u)]. The initial condition is exact: steady (a(0) = u(0)) leaves
a(0) ∈ [u_lo, u_hi] (backward Euler, where u(0) is in no other row), forces ρ(0) = 0
(trapezoidal) or a(1) = a(0) (held schemes: the step from a steady state with its own excitation
stays there, as every rate has the sign of u − a); periodic is a(0) = a(K−1); free adds nothing.
Activations stay in [0, 1] (with u ≥ 0, backward Euler cannot leave it; the other schemes bound
a(k) there in Phase II itself).

The relaxation replaces each rate interval by linear cuts below the convex envelope of a rigorous
piecewise-linear lower bound of min_u R and above the concave envelope of an upper bound of max_u R
(``envelopes.RateBounds``, with the proof that no exact point violates them), keeps everything else
exactly and minimizes the same cost (``physinv.certify.cost``, from ``physinv.objective.objective_terms``)
with Clarabel.
Every point of Phase II's feasible set is feasible here, at the same cost, so the optimum here is
below every Phase II objective value: a lower bound. Reported as a bound it is reduced by Clarabel's
gap tolerance (``bound_from``), since Clarabel stops within it of the optimum.

Cuts are added lazily (``Relaxation.solve``): all cuts of all relations would be ~600 per relation;
the program starts with the hull edges at given reference points (the Phase II and Phase I
solutions) and adds, round after round, the edge under or over each relaxed point that violates the
envelope by more than ``tol``. Every round's optimum is itself a valid bound (fewer valid cuts),
the later ones tighter.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.sparse as sp

from physinv.certify.cost import relaxation_cost
from physinv.certify.envelopes import RateBounds, rate_bounds
from physinv.certify.program import ExactProgram, NotCovered
from physinv.status import Status, from_cvxpy

__all__ = ["Relations", "relations", "Relaxation", "RelaxationSolution", "CutPool", "CLARABEL_CERTIFY_OPTIONS"]

CLARABEL_CERTIFY_OPTIONS: dict[str, Any] = {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7,
                                            "direct_solve_method": "qdldl"}
"""Clarabel's settings for the relaxation. The bound subtracts the gap tolerance (``bound_from``), so
1e-7 costs at most 1e-7 of relative gap; measured against 1e-8 on the walking right leg: the same
single round and the gap 6.05e-6 → 6.14e-6."""

NEAR = 2e-2
"""A reference point's hull edge starts the pool where the point lies within this distance of the
envelope (ts·ρ, activation units); the rounds add any other edge the relaxed point violates.
Measured (CPU s, rounds, cuts; load ~20 on 2 cores): walking right leg all edges 0.19 s / 1 / 9040,
2e-2 0.076 / 1 / 2801, 2e-3 0.067 / 1 / 2634, the same bound; GC5 ss1 (80 muscles × 110 samples,
saturating muscles) 2e-2 2.63 s / 4 / 5626, 2e-3 3.12 / 7 / 4681; He 60 Hz 0.20 / 4 and 0.23 / 5
(adding each edge's neighbours too changed no round count)."""


@dataclass(frozen=True, eq=False)
class Relations:
    """The relaxation's linear data: z = [a (K·J), extra rates (K·J, trapezoidal only)] and the
    relations ρ_r = (Mrho z)_r ∈ [Rlo_g(x_r), Rhi_g(x_r)], x_r = (Mx z)_r of group g = group[r]."""

    nz: int
    Mx: sp.csr_matrix  # [R, nz]
    Mrho: sp.csr_matrix  # [R, nz] (1/s)
    muscle: np.ndarray  # [R]
    sample: np.ndarray  # [R] the sample k of the relation's excitation u(k)
    group: np.ndarray  # [R] index into ``bounds``
    bounds: list[RateBounds]
    E: sp.csr_matrix  # [m, nz] extra equalities E z = 0 (scheme rows, initial condition)
    z_lo: np.ndarray
    z_hi: np.ndarray
    ts: float

    @property
    def n(self) -> int:
        return self.Mx.shape[0]


def _groups(prog: ExactProgram, x_points: int, u_points: int) -> tuple[np.ndarray, list[RateBounds]]:
    """Per muscle, the index of its RateBounds (muscles with equal parameters and excitation range share one)."""
    K, J = prog.K, prog.J
    ulo, uhi = prog.u_lo.reshape(K, J), prog.u_hi.reshape(K, J)
    if np.any(ulo != ulo[0]) or np.any(uhi != uhi[0]):
        raise NotCovered(f"block {prog.label!r}: excitation bounds that change over time have no certificate yet")
    keys: dict[tuple, int] = {}
    out: list[RateBounds] = []
    group = np.empty(J, int)
    for j in range(J):
        m = prog.model.subset([j])
        key = (repr(m.to_dict()), float(ulo[0, j]), float(uhi[0, j]))
        if key not in keys:
            keys[key] = len(out)
            out.append(rate_bounds(m, prog.scheme, prog.ts, float(ulo[0, j]), float(uhi[0, j]),
                                   x_points=x_points, u_points=u_points))
        group[j] = keys[key]
    return group, out


def relations(prog: ExactProgram, *, x_points: int | None = None, u_points: int | None = None) -> Relations:
    """The relations, extra equalities and bounds of ``prog``'s scheme and initial condition (module docstring)."""
    from physinv.certify import envelopes

    K, J, ts, scheme, initial = prog.K, prog.J, prog.ts, prog.scheme, prog.initial
    KJ = K * J
    gj, bounds = _groups(prog, x_points or envelopes.X_POINTS, u_points or envelopes.U_POINTS)
    trap = scheme == "trapezoidal"
    nz = 2 * KJ if trap else KJ
    steady = initial == "steady"
    idx = np.arange(KJ).reshape(K, J)
    z_lo, z_hi = np.zeros(nz), np.ones(nz)
    eq_blocks: list[sp.csr_matrix] = []

    def rows_of(cols_vals: list[tuple[np.ndarray, float]]) -> sp.csr_matrix:
        """One row per entry of the index arrays: Σ value · z[index]."""
        n = cols_vals[0][0].size
        rows = np.concatenate([np.arange(n)] * len(cols_vals))
        cols = np.concatenate([c for c, _ in cols_vals])
        vals = np.concatenate([np.full(n, v) for _, v in cols_vals])
        return sp.csr_matrix((vals, (rows, cols)), shape=(n, nz))

    def eq(cols_vals: list[tuple[np.ndarray, float]]) -> None:
        eq_blocks.append(rows_of(cols_vals))

    if trap:
        k0 = 1 if steady else 0
        ks = np.arange(k0, K)
        rho = KJ + idx[ks].ravel()
        x_cols = [(idx[ks].ravel(), 1.0)]
        rho_cols = [(rho, 1.0)]
        # a(k+1) − a(k) − ts/2 (ρ(k) + ρ(k+1)) = 0
        eq([(idx[1:].ravel(), 1.0), (idx[:-1].ravel(), -1.0), (KJ + idx[:-1].ravel(), -ts / 2),
            (KJ + idx[1:].ravel(), -ts / 2)])
        rmin = np.array([b.lower.min() for b in bounds])[gj]
        rmax = np.array([b.upper.max() for b in bounds])[gj]
        z_lo[KJ:], z_hi[KJ:] = np.tile(rmin, K), np.tile(rmax, K)
        if steady:
            z_lo[KJ: KJ + J] = z_hi[KJ: KJ + J] = 0.0  # ρ(0) = rate(a(0), a(0)) = 0
    elif scheme == "backward_euler":
        ks = np.arange(1, K)
        x_cols = [(idx[ks].ravel(), 1.0)]
        rho_cols = [(idx[ks].ravel(), 1.0 / ts), (idx[ks - 1].ravel(), -1.0 / ts)]
    else:  # midpoint, exact_zoh: relation k ties a(k), a(k+1) and u(k)
        ks = np.arange(1 if steady else 0, K - 1)
        if steady:  # a(1) = a(0)
            eq([(idx[1], 1.0), (idx[0], -1.0)])
        x_cols = ([(idx[ks].ravel(), 0.5), (idx[ks + 1].ravel(), 0.5)] if scheme == "midpoint"
                  else [(idx[ks].ravel(), 1.0)])
        rho_cols = [(idx[ks + 1].ravel(), 1.0 / ts), (idx[ks].ravel(), -1.0 / ts)]
    if steady:  # a(0) = u(0) ∈ [u_lo, u_hi]
        z_lo[:J] = np.maximum(z_lo[:J], prog.u_lo[:J])
        z_hi[:J] = np.minimum(z_hi[:J], prog.u_hi[:J])
    elif initial == "periodic":
        eq([(idx[0], 1.0), (idx[K - 1], -1.0)])
    E = sp.vstack(eq_blocks, format="csr") if eq_blocks else sp.csr_matrix((0, nz))
    muscle = np.tile(np.arange(J), ks.size)
    return Relations(nz, rows_of(x_cols), rows_of(rho_cols), muscle, np.repeat(ks, J), gj[muscle], bounds, E,
                     z_lo, z_hi, ts)


@dataclass
class CutPool:
    """Linear cuts ts·(ρ_r − β x_r) ≥ ts·α (side +1, below ρ) or ≤ (side −1, above), r a relation index."""

    rel: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    beta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    alpha: np.ndarray = field(default_factory=lambda: np.zeros(0))
    side: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    def __len__(self) -> int:
        return int(self.rel.size)

    def add(self, rel: np.ndarray, beta: np.ndarray, alpha: np.ndarray, side: np.ndarray) -> int:
        """Add the cuts not in the pool yet; returns how many were new."""
        rel, beta, alpha, side = (np.atleast_1d(np.asarray(v)) for v in (rel, beta, alpha, side))
        side = np.broadcast_to(side, rel.shape)
        new = np.ones(rel.size, bool)
        if len(self):
            have = set(zip(self.rel.tolist(), self.side.tolist(), self.beta.tolist(), self.alpha.tolist()))
            new = np.array([k not in have for k in zip(rel.tolist(), side.tolist(), beta.tolist(), alpha.tolist())])
        # duplicates within the batch
        _, first = np.unique(np.stack([rel, side, beta, alpha]), axis=1, return_index=True)
        keep = np.zeros(rel.size, bool)
        keep[first] = True
        new &= keep
        self.rel = np.concatenate([self.rel, rel[new]])
        self.beta = np.concatenate([self.beta, beta[new]])
        self.alpha = np.concatenate([self.alpha, alpha[new]])
        self.side = np.concatenate([self.side, side[new]])
        return int(new.sum())

    def copy(self) -> "CutPool":
        return CutPool(self.rel.copy(), self.beta.copy(), self.alpha.copy(), self.side.copy())


@dataclass
class RelaxationSolution:
    """A solved relaxation: ``lower_bound`` (the certified bound, NaN when unsolved), its point and the rounds."""

    status: Status  # physinv.status.Status of Clarabel's solve (through cvxpy)
    lower_bound: float
    objective: float
    a: np.ndarray
    c: np.ndarray
    z: np.ndarray
    rounds: int
    n_cuts: int
    max_hull_violation: float  # largest violation of the envelopes at the last point (activation units)
    wall_s: float
    solve_s: float
    history: list[float] = field(default_factory=list)  # the bound after every round
    pool: CutPool = field(default_factory=CutPool)  # the cuts of the last round
    # multipliers of the equilibrium rows (cvxpy's sign: the Lagrangian adds λ·(eq_a a + eq_c c − eq_rhs))
    equilibrium_dual: np.ndarray = field(default_factory=lambda: np.zeros(0))
    extra_dual: np.ndarray = field(default_factory=lambda: np.zeros(0))  # of ``Relations.E``'s rows, same sign

    @property
    def success(self) -> bool:
        return self.status is Status.OPTIMAL


def bound_from(value: float, options: dict[str, Any] = CLARABEL_CERTIFY_OPTIONS) -> float:
    """A certified bound from a Clarabel optimum: the value less Clarabel's duality-gap tolerance."""
    return value - (options["tol_gap_abs"] + options["tol_gap_rel"] * abs(value))


class Relaxation:
    """The relaxation of one block's Phase II program (module docstring), solved for ranges of x.

    ``ranges`` (``solve``) restricts relation r to x_r ∈ [grid[lo[r]], grid[hi[r]]] (grid indices of
    its group's ``RateBounds``): the cuts of that relation then come from the hulls over that range
    only and the range is imposed, as a branch of ``branch_and_bound`` does. Default: [0, 1]."""

    def __init__(self, prog: ExactProgram, *, x_points: int | None = None, u_points: int | None = None) -> None:
        t0 = time.perf_counter()
        self.prog = prog
        self.rel = relations(prog, x_points=x_points, u_points=u_points)
        self.build_s = time.perf_counter() - t0

    def full_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.rel.n
        return np.zeros(n, int), np.array([self.rel.bounds[g].x.size - 1 for g in self.rel.group])

    def point_x_rho(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.rel.Mx @ z, self.rel.Mrho @ z

    def z_of(self, a: np.ndarray) -> np.ndarray:
        """z of activations ``a`` (flat [K*J]; a full z is returned as it is); trapezoidal's extra rates
        from its rows, forward from ρ(0) = 0."""
        a = np.asarray(a, float).ravel()
        if self.rel.nz == a.size:
            return a
        # trapezoidal: ρ(k) solves a(k+1) − a(k) = ts/2 (ρ(k) + ρ(k+1)); from ρ(0) = 0 forward
        K, J, ts = self.prog.K, self.prog.J, self.prog.ts
        A = a.reshape(K, J)
        rho = np.zeros((K, J))
        for k in range(K - 1):
            rho[k + 1] = 2 * (A[k + 1] - A[k]) / ts - rho[k]
        return np.concatenate([a, rho.ravel()])

    # -- cuts -------------------------------------------------------------------------------
    def separate(self, z: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float | None = None
                 ) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """The hull edges at the point z for every relation (or only those violated by more than ``tol``,
        in activation units ts·ρ): ((rel, beta, alpha, side), violation [R] of the hulls at z)."""
        rel = self.rel
        x, rho = self.point_x_rho(z)
        viol = np.zeros(rel.n)
        out: list[tuple[np.ndarray, ...]] = []
        keys = np.stack([rel.group, lo, hi], axis=1)
        uniq, inv = np.unique(keys, axis=0, return_inverse=True)
        inv = inv.ravel()
        for q, (g, i0, i1) in enumerate(uniq):
            r = np.flatnonzero(inv == q)
            b = rel.bounds[g]
            lx, ly, ux, uy = b.envelope_pieces(i0, i1)
            for side, hx, hy in ((1, lx, ly), (-1, ux, uy)):
                xr = np.clip(x[r], hx[0], hx[-1])
                env = np.interp(xr, hx, hy)
                v = rel.ts * (env - rho[r]) * side  # > 0: violated
                viol[r] = np.maximum(viol[r], v)
                pick = r if tol is None else r[v > tol]
                if not pick.size:
                    continue
                if hx.size < 2:
                    out.append((pick, np.zeros(pick.size), np.full(pick.size, hy[0]), np.full(pick.size, side)))
                    continue
                s = np.clip(np.searchsorted(hx, x[pick], side="right") - 1, 0, hx.size - 2)
                beta = (hy[s + 1] - hy[s]) / (hx[s + 1] - hx[s])
                out.append((pick, beta, hy[s] - beta * hx[s], np.full(pick.size, side)))
        if not out:
            e = np.zeros(0)
            return (e.astype(int), e, e, e.astype(int)), viol
        return tuple(np.concatenate(p) for p in zip(*out)), viol

    def exact_violation(self, z: np.ndarray) -> np.ndarray:
        """[R] how far (activation units, ts·ρ) each relation at z lies outside the rigorous rate
        interval [PL[L](x), PL[U](x)] of the full grid (0 inside): what branching can remove."""
        rel = self.rel
        x, rho = self.point_x_rho(z)
        out = np.zeros(rel.n)
        for g, b in enumerate(rel.bounds):
            r = np.flatnonzero(rel.group == g)
            xr = np.clip(x[r], 0.0, 1.0)
            out[r] = rel.ts * np.maximum(0.0, np.maximum(np.interp(xr, b.x, b.lower) - rho[r],
                                                         rho[r] - np.interp(xr, b.x, b.upper)))
        return out

    # -- the program ------------------------------------------------------------------------
    def _solve_once(self, cuts: CutPool, lo: np.ndarray, hi: np.ndarray, restricted: np.ndarray
                    ) -> tuple[str, float, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray], float]:
        import cvxpy as cp

        rel, prog, tr = self.rel, self.prog, self.prog.tr
        KJ, A = prog.K * prog.J, prog.A
        # the activations are a variable of their own (the cost's quadratic form is then on a variable,
        # without cvxpy's auxiliary copy, ``physinv.certify.cost``); trapezoidal's rates another
        a = cp.Variable(KJ, name="a")
        r = cp.Variable(rel.nz - KJ, name="rates") if rel.nz > KJ else None

        def times(M: sp.csr_matrix) -> Any:
            M = sp.csc_matrix(M)
            return M[:, :KJ] @ a + (M[:, KJ:] @ r if r is not None else 0)

        cons = [a >= rel.z_lo[:KJ], a <= rel.z_hi[:KJ]]
        if r is not None:
            cons += [r >= rel.z_lo[KJ:], r <= rel.z_hi[KJ:]]
        c = None
        if A:
            c = cp.Variable(prog.K * A, name="c")
            fin_lo, fin_hi = np.isfinite(prog.c_lo), np.isfinite(prog.c_hi)
            if fin_lo.any():
                cons.append(c[np.flatnonzero(fin_lo)] >= prog.c_lo[fin_lo])
            if fin_hi.any():
                cons.append(c[np.flatnonzero(fin_hi)] <= prog.c_hi[fin_hi])
        lhs = tr.eq_a @ a + (tr.eq_c @ c if A else 0)
        equilibrium = lhs == tr.eq_rhs
        cons.append(equilibrium)
        extra = times(rel.E) == 0 if rel.E.shape[0] else None
        if extra is not None:
            cons.append(extra)
        if len(cuts):
            M = rel.ts * (rel.Mrho[cuts.rel] - sp.diags(cuts.beta) @ rel.Mx[cuts.rel])
            rhs = rel.ts * cuts.alpha
            low = cuts.side > 0
            if low.any():
                cons.append(times(M[np.flatnonzero(low)]) >= rhs[low])
            if (~low).any():
                cons.append(times(M[np.flatnonzero(~low)]) <= rhs[~low])
        if restricted.size:
            grid_lo = np.array([rel.bounds[rel.group[r]].x[lo[r]] for r in restricted])
            grid_hi = np.array([rel.bounds[rel.group[r]].x[hi[r]] for r in restricted])
            Mr = rel.Mx[restricted]
            cons += [times(Mr) >= grid_lo, times(Mr) <= grid_hi]
        prob = cp.Problem(cp.Minimize(relaxation_cost(tr, {"a": a, **({"c": c} if A else {})})), cons)
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():  # "inaccurate" comes back as the status, handled by the callers
                warnings.simplefilter("ignore")
                prob.solve(solver=cp.CLARABEL, **CLARABEL_CERTIFY_OPTIONS)
            status = from_cvxpy(prob.status)  # no time limit is set: a user_limit is Clarabel's iteration limit
        except cp.error.SolverError:
            status = Status.ERROR
        dt = time.perf_counter() - t0
        if status is not Status.OPTIMAL or a.value is None:
            nan = (np.full(tr.eq_rhs.size, np.nan), np.full(rel.E.shape[0], np.nan))
            return status, float("nan"), np.full(rel.nz, np.nan), np.full(prog.K * A, np.nan), nan, dt
        cv = np.asarray(c.value, float) if A else np.zeros(0)
        zv = np.concatenate([a.value, r.value]) if r is not None else np.asarray(a.value)
        duals = (np.asarray(equilibrium.dual_value, float),
                 np.asarray(extra.dual_value, float).ravel() if extra is not None else np.zeros(0))
        return status, float(prob.value), np.asarray(zv, float), cv, duals, dt

    def solve(self, *, references: Sequence[np.ndarray] = (), cuts: CutPool | None = None,
              ranges: tuple[np.ndarray, np.ndarray] | None = None, tol: float = 1e-6, max_rounds: int = 30,
              time_limit_s: float | None = None, near: float | None = NEAR) -> RelaxationSolution:
        """Solve with lazily added cuts (module docstring).

        ``references``: activations (flat [K*J]) whose hull edges start the pool (e.g. Phase II's and
        Phase I's solutions), those within ``near`` of the envelope (None: all); ``cuts``: a pool to start from (kept and extended in place; cuts must be
        valid on ``ranges``); ``tol``: the envelope violation (ts·ρ, activation units) that adds a cut;
        ``max_rounds``/``time_limit_s``: stop adding cuts (the last bound stays valid)."""
        t0 = time.perf_counter()
        full_lo, full_hi = self.full_ranges()
        lo, hi = (full_lo, full_hi) if ranges is None else (np.asarray(ranges[0]), np.asarray(ranges[1]))
        restricted = np.flatnonzero((lo != full_lo) | (hi != full_hi))
        pool = cuts if cuts is not None else CutPool()
        for a_ref in references:
            if a_ref is not None and np.all(np.isfinite(a_ref)):
                pool.add(*self.separate(self.z_of(a_ref), lo, hi, tol=None if near is None else -near)[0])
        if not len(pool):  # no reference: the edges at mid-range
            pool.add(*self.separate(self.z_of(np.full(self.prog.K * self.prog.J, 0.5)), lo, hi)[0])
        history: list[float] = []
        solve_s = 0.0
        rounds, viol_max = 0, float("nan")
        status, value, z, c, lam = Status.NOT_RUN, float("nan"), np.zeros(0), np.zeros(0), (np.zeros(0), np.zeros(0))
        while True:
            status, value, z, c, lam, dt = self._solve_once(pool, lo, hi, restricted)
            solve_s += dt
            rounds += 1
            if status is not Status.OPTIMAL:
                break
            history.append(bound_from(value))
            new, viol = self.separate(z, lo, hi, tol=tol)
            viol_max = float(viol.max()) if viol.size else 0.0
            if not new[0].size or rounds >= max_rounds:
                break
            if time_limit_s is not None and time.perf_counter() - t0 > time_limit_s:
                break
            if pool.add(*new) == 0:
                break
        KJ = self.prog.K * self.prog.J
        lb = history[-1] if status is Status.OPTIMAL else float("nan")
        return RelaxationSolution(status, lb, value, z[:KJ] if z.size else z, c, z, rounds, len(pool), viol_max,
                                  time.perf_counter() - t0, solve_s, history, pool, *lam)
