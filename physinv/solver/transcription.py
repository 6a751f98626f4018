"""The data every program of a block shares: variable layout, bounds, equilibrium, objective weights.

Decision quantities (the same for Phase I, Phase II and the classical inverse; named segments of
one flat vector, ``physinv.solver.layout``), sample-major: activations a[k*J + j], excitations
u[k*J + j], actuator controls c[k*A + i], EMG scale factors s. Musculotendon force is eliminated through the affine contraction model F = v + w·a (exact for
rigid tendons; the identified line for compliant ones), so moment equilibrium is linear in (a, c):

    Σ_j R[k,n,j] (v[k,j] + w[k,j] a[k,j]) + Σ_i B[n,i] c[k,i] = τ[k,n]    for every k, n.

Equilibrium rows are scaled by 1/max(1, max_k |τ[:,n]|) per dof, so solver tolerances mean
the same for a 140 N·m ankle and a 5 N·m arm; residuals are always reported unscaled (N·m or N).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from physinv.errors import PhysinvInputError
from physinv.objective import Objective, ObjectiveData, numpy_quantities, objective_data, objective_terms
from physinv.physiology.discretization import INITIAL_CONDITIONS  # noqa: F401 (phase1/phase2 import it from here)
from physinv.problem import Problem, moment_sum
from physinv.solver.layout import QUANTITIES, Solution, VariableLayout, block_layout
from physinv.terms import TERMS, ForceParts

InitialCondition = Literal["free", "steady", "periodic"]


@dataclass(frozen=True)
class AffineContraction:
    """F = offset + slope·a (N), arrays [K, J]; ``r2`` [K, J] of the line fit (1 for rigid tendons)."""

    offset: np.ndarray
    slope: np.ndarray
    r2: np.ndarray


@dataclass(frozen=True, eq=False)
class TendonRows:
    """Moment equilibrium with the compliant muscles' forces as Fmax·F~T (``Transcription.tendon_rows``):
    Σ eq_a a + eq_f F~T (+ eq_c c) = rhs, scaled as the block's rows; ``force_map`` [K*J, K*Jc] maps
    F~T to F/C of those muscles and ``keep`` [K*J] is 0 on their entries of the affine force."""

    eq_a: sp.csr_matrix
    eq_f: sp.csr_matrix
    rhs: np.ndarray
    keep: np.ndarray
    force_map: sp.csr_matrix


@dataclass(frozen=True, eq=False)
class Transcription:
    """A block's programs in matrix form (see module docstring).

    ``tendon`` [Jc]: the muscles (block columns) whose normalized tendon force F~T is a decision
    quantity of Phase I and Phase II (compliant tendons with the exact contraction); their affine
    line (``contraction``) stays the classical inverse's and MSO's model. ``synergies`` [J, G]: the
    activations are a = W·syn at every sample, syn ≥ 0 the ``syn`` quantity (Phase I and II).
    ``curves``: the curve family of the contraction (``physinv.physiology.curve_variants``), which
    the ``tendon`` muscles' exact dynamics and bounds are written on."""

    problem: Problem
    contraction: AffineContraction
    objective: Objective
    weights: ObjectiveData
    eq_a: sp.csr_matrix  # [K*N, K*J] scaled
    eq_c: sp.csr_matrix  # [K*N, K*A] scaled
    eq_rhs: np.ndarray  # [K*N] scaled
    row_scale: np.ndarray  # [K*N] the scale applied (divide a scaled residual by it to get N·m)
    tendon: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    synergies: np.ndarray | None = None  # [J, G] W of a = W·syn (``physinv.solver.synergies``), None: none
    curves: str = "degroote_fregly"

    @property
    def K(self) -> int:
        return self.problem.n_samples

    @property
    def J(self) -> int:
        return self.problem.n_muscles

    @property
    def N(self) -> int:
        return self.problem.n_dofs

    @property
    def A(self) -> int:
        return len(self.problem.actuators)

    def bounds(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Lower/upper bounds of a, u, c (flat), and of the tendon forces F~T of the ``tendon``
        muscles (per sample: ``physinv.physiology.contraction.tendon_force_bounds``)."""
        p, K = self.problem, self.K
        a = (np.zeros(K * self.J), np.ones(K * self.J))
        u = (np.tile(p.min_excitation, K), np.tile(p.max_excitation, K))
        c = (np.tile(p.actuators.min_control, K), np.tile(p.actuators.max_control, K))
        out = {"a": a, "u": u, "c": c}
        if self.tendon.size:
            out["ft"] = tuple(np.ravel(b) for b in self.tendon_force_bounds[:2])
        return out

    @cached_property
    def tendon_force_bounds(self) -> Any:
        """[K, Jc] bounds of F~T of the ``tendon`` muscles (their fiber stays in the curves' domain) and
        their slack samples (``physinv.physiology.contraction.TendonBounds``)."""
        from physinv.physiology.contraction import tendon_force_bounds

        cols = self.tendon
        return tendon_force_bounds(self.problem.muscles.subset(cols), np.asarray(self.problem.lmt)[:, cols], self.curves)

    def layout(self, compliant: int | None = None) -> VariableLayout:
        """The block's decision vector: a, u, c, the tendon states of ``compliant`` muscles (default:
        the ``tendon`` ones), and the quantities the active terms add (EMG scale factors)."""
        added = {k: v[0].size for t, d in self.weights.terms.items() for k, v in TERMS[t].variables(d).items()}
        n = self.tendon.size if compliant is None else compliant
        G = 0 if self.synergies is None else self.synergies.shape[1]
        return block_layout(self.K, self.J, self.A, compliant=n, scales=added.pop("s", 0), synergies=G)

    @cached_property
    def synergy_map(self) -> sp.csr_matrix:
        """[K*J, K*G] I_K ⊗ W: flat a = synergy_map @ flat syn (``synergies``)."""
        return sp.kron(sp.identity(self.K, format="csr"), sp.csr_matrix(self.synergies), format="csr")

    @cached_property
    def tendon_rows(self) -> TendonRows:
        """The equilibrium rows with the ``tendon`` muscles' forces on F~T (``TendonRows``)."""
        p, cols = self.problem, self.tendon
        K, N, J, Jc = self.K, self.N, self.J, cols.size
        keep = np.ones((K, J))
        keep[:, cols] = 0.0
        keep = keep.ravel()
        eq_a = (self.eq_a @ sp.diags(keep)).tocsr()
        fmax = np.asarray(p.muscles.max_isometric_force)[cols]
        scale_n = self.row_scale[:N]
        R = np.asarray(p.moment_arms)[:, :, cols] * fmax[None, None, :] * scale_n[None, :, None]
        k, n, j = np.nonzero(R)
        eq_f = sp.csr_matrix((R[k, n, j], (k * N + n, k * Jc + j)), shape=(K * N, K * Jc))
        passive_c = moment_sum(np.asarray(p.moment_arms)[:, :, cols], self.contraction.offset[:, cols])
        rhs = self.eq_rhs + (passive_c * scale_n[None, :]).ravel()
        C = self.weights.force_scale[cols]
        rows = (np.arange(K)[:, None] * J + cols[None, :]).ravel()
        S = sp.csr_matrix((np.tile(fmax / C, K), (rows, np.arange(K * Jc))), shape=(K * J, K * Jc))
        return TendonRows(eq_a, eq_f, rhs, keep, S)

    def force_with_tendon(self, a: np.ndarray, ft: np.ndarray) -> np.ndarray:
        """[K, J] musculotendon force (N): affine in ``a`` (flat or [K, J]), Fmax·F~T (``ft`` [K*Jc])
        for the ``tendon`` muscles."""
        F = self.force(a)
        if self.tendon.size:
            fmax = np.asarray(self.problem.muscles.max_isometric_force)[self.tendon]
            F[:, self.tendon] = np.reshape(ft, (self.K, self.tendon.size)) * fmax
        return F

    def bounds_of(self, layout: VariableLayout, given: dict[str, tuple[np.ndarray, np.ndarray]] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Flat (lower, upper) bounds of every entry of ``layout``: the problem's for a, u, c, the
        terms' for what they add, ``given`` ones (a program's own quantities, e.g. Phase II's metabolic
        epigraph), the quantity's own (``QUANTITIES``) otherwise."""
        b = self.bounds()
        for t, d in self.weights.terms.items():
            b.update({k: (lo, hi) for k, (lo, hi, _) in TERMS[t].variables(d).items()})
        b.update(given or {})
        lo = {s.name: b[s.name][0] if s.name in b else np.full(s.size, QUANTITIES[s.name].bounds[0]) for s in layout}
        hi = {s.name: b[s.name][1] if s.name in b else np.full(s.size, QUANTITIES[s.name].bounds[1]) for s in layout}
        return layout.pack(lo), layout.pack(hi)

    def start_of(self, layout: VariableLayout, parts: dict[str, np.ndarray]) -> np.ndarray:
        """A start vector: ``parts`` where given, the terms' starts for what they add (EMG scales)."""
        starts = {k: v[2] for t, d in self.weights.terms.items() for k, v in TERMS[t].variables(d).items()}
        return layout.pack({**{k: v for k, v in starts.items() if k in layout},
                            **{k: v for k, v in parts.items() if v is not None and np.size(v)}})

    def solution(self, layout: VariableLayout, parts: dict[str, np.ndarray] | None, report: Any,
                 multipliers: dict[str, np.ndarray] | None = None, force: np.ndarray | None = None) -> Solution:
        """A :class:`Solution` of ``parts`` (flat arrays by quantity; forces from the affine
        contraction model unless given); ``parts`` None: a failed solve, NaN everywhere."""
        if parts is None:
            x = np.full(layout.size, np.nan)
            return Solution(layout, x, np.full(self.K * self.J, np.nan), report)
        x = layout.pack(parts)
        if force is None:
            F = (self.force_with_tendon(layout.take(x, "a"), layout.take(x, "ft")) if "ft" in layout
                 else self.force(layout.take(x, "a"))).ravel()
        else:
            F = np.ravel(force)
        return Solution(layout, x, F, report, {}, multipliers)

    def force(self, a: np.ndarray) -> np.ndarray:
        """[K, J] musculotendon force (N) of activations [K, J] or flat."""
        a = np.asarray(a).reshape(self.K, self.J)
        return self.contraction.offset + self.contraction.slope * a

    def force_normalized_parts(self) -> ForceParts:
        """F/C in the block's quantities: (offset/C, slope/C) flat, so that F/C = offset/C + (slope/C)·a,
        but Fmax/C · F~T for the ``tendon`` muscles (``physinv.terms.ForceParts``)."""
        C = self.weights.force_scale
        off, slope = (self.contraction.offset / C).ravel(), (self.contraction.slope / C).ravel()
        if not self.tendon.size:
            return ForceParts(off, slope)
        rows = self.tendon_rows
        index = (np.arange(self.K)[:, None] * self.J + self.tendon[None, :]).ravel()
        fmax = np.asarray(self.problem.muscles.max_isometric_force)[self.tendon]
        return ForceParts(off * rows.keep, slope * rows.keep, index, np.tile(fmax / C[self.tendon], self.K))

    def equilibrium_residual(self, a: np.ndarray, c: np.ndarray) -> np.ndarray:
        """[K, N] unscaled residual Σ R F + B c − τ (N·m or N)."""
        r = self.eq_a @ np.ravel(a) + (self.eq_c @ np.ravel(c) if self.A else 0.0) - self.eq_rhs
        return (r / self.row_scale).reshape(self.K, self.N)


def evaluate(tr: Transcription, sol: Solution) -> dict[str, float]:
    """The objective terms at a solution (its forces in N), with the solvers' own term definitions."""
    x = numpy_quantities(tr.weights, tr.K, tr.J, a=sol.a, u=sol.u, c=sol.c, force=sol.force, s=sol.s,
                         ft=sol["ft"], dft=sol["dft"])
    return {k: float(v) for k, v in objective_terms(tr.weights, x).items()}


def transcribe(problem: Problem, contraction: AffineContraction, objective: Objective,
               tendon: np.ndarray | None = None, *, synergies: np.ndarray | None = None,
               curves: str = "degroote_fregly") -> Transcription:
    """Build the shared matrices of ``problem`` for the given contraction model and objective;
    ``tendon``: the muscles whose tendon force is a decision quantity (``Transcription.tendon``);
    ``synergies``: W [J, G] of a = W·syn (``Transcription.synergies``); ``curves``: the curve family
    (``Transcription.curves``)."""
    K, N, J = problem.n_samples, problem.n_dofs, problem.n_muscles
    A = len(problem.actuators)
    R = problem.moment_arms
    scale_n = 1.0 / np.maximum(1.0, np.abs(problem.joint_moments).max(axis=0))  # [N]
    row_scale = np.tile(scale_n, K)
    coef = R * contraction.slope[:, None, :] * scale_n[None, :, None]  # [K, N, J]
    k, n, j = np.nonzero(coef)
    eq_a = sp.csr_matrix((coef[k, n, j], (k * N + n, k * J + j)), shape=(K * N, K * J))
    B = problem.actuation_matrix() * scale_n[:, None]  # [N, A]
    eq_c = sp.kron(sp.identity(K, format="csr"), sp.csr_matrix(B), format="csr") if A else sp.csr_matrix((K * N, 0))
    passive = moment_sum(R, contraction.offset)
    rhs = ((problem.joint_moments - passive) * scale_n[None, :]).ravel()
    cols = np.zeros(0, int) if tendon is None else np.asarray(tendon, int)
    W = None
    if synergies is not None:
        W = np.asarray(synergies, float)
        if W.ndim != 2 or W.shape[0] != J or not np.all(np.isfinite(W)) or np.any(W < 0):
            raise PhysinvInputError(f"synergy weights must be a finite non-negative [J={J}, G] matrix, got shape "
                                    f"{W.shape}")
    return Transcription(problem, contraction, objective, objective_data(objective, problem), eq_a, eq_c, rhs, row_scale,
                         cols, W, curves)


def window(tr: Transcription, k0: int, k1: int) -> Transcription:
    """The transcription of samples k0..k1-1 of ``tr``: the same rows, columns, weights and scales
    (quadrature weights and row scales of the whole block, so window objectives add up). Not for
    blocks with a term that spans the whole trial (EMG scale factors, metabolic energy)."""
    K, N, J, A = tr.K, tr.N, tr.J, tr.A
    if not 0 <= k0 < k1 <= K:
        raise ValueError(f"window [{k0}, {k1}) outside the block's {K} samples")
    rows = np.arange(k0, k1)
    kj, kn, ka = slice(k0 * J, k1 * J), slice(k0 * N, k1 * N), slice(k0 * A, k1 * A)
    if not tr.weights.windowable:
        raise ValueError(f"a block with the term(s) {[k for k in tr.weights.terms if not TERMS[k].windowable]} "
                         "has no windows: they span the whole trial")
    weights = tr.weights.window(k0, k1, J, A)
    c = tr.contraction
    return Transcription(
        tr.problem.time_slice(float(tr.problem.time[k0]), float(tr.problem.time[k1 - 1])), AffineContraction(c.offset[rows], c.slope[rows], c.r2[rows]), tr.objective,
        weights, tr.eq_a[kn, kj], tr.eq_c[kn, ka], tr.eq_rhs[kn], tr.row_scale[kn])
