"""Phase II: the exact nonconvex physiological inverse (CasADi + IPOPT), hot-started by Phase I.

The program is Phase I's with the identified linear activation model replaced by the exact
nonlinear activation dynamics, discretized with the same scheme the identification used
(``physinv.physiology.discretization``; backward Euler by default). Rigid tendons keep the affine
contraction model, which is exact for them. Compliant tendons (``Transcription.tendon``) have their
normalized tendon force F~T and its rate dF~T/dt as variables with the implicit fiber–tendon
equilibrium of De Groote et al. (2016) at every sample (``compliant_dynamics_residual``, on the
curves of the settings' family, ``Transcription.curves``), integrated
by backward Euler (trapezoidal with the trapezoidal activation scheme:
``contraction.tendon_scheme``), F~T bounded per sample so that the fiber stays in the curves'
domain (slack samples fixed at 0 without equilibrium: ``tendon_force_bounds``), dF~T/dt scaled by
10 (``Quantity.scale``), and tied at t0 by static equilibrium (dF~T/dt(0) = 0, the steady initial
condition) or periodicity; the start is Phase I's tendon states (``initial_tendon_force``).

Formulation choices (each measured on this project's 2-core machines, METHOD.md §5):
* variables a, u ∈ [0, 1] and actuator controls c, forces eliminated (F = v + w·a) and the force
  cost written on F/Fmax, so every variable is O(1) (forces in newtons cost ~2× the iterations);
* a vectorized MX graph over the whole (J × K) activation matrix, simple bounds passed to IPOPT
  as variable bounds, linear equilibrium as a sparse matrix product;
* exact Hessian (limited-memory was 12–15× slower), MUMPS (SPRAL 4× slower) without its matching,
  AMD ordering (``MUMPS_OPTIONS``: linear fill in the trial length; every cost);
* with an effort cost and backward Euler, a(k ≥ 1) of muscles whose excitation floor is 0 bounded
  at −0.1 instead of 0 (``IMPLIED_ACTIVATION_FLOOR``: u ≥ 0 implies a ≥ 0);
* effort costs start from Phase I's primal point and multipliers (``Phase2.warm_start``, IPOPT's
  warm-start mode, ``WARM_START_OPTIONS``); metabolic costs, schemes other than
  backward Euler, compliant tendons and EMG terms from the primal point only, with a smaller
  initial barrier parameter (``HOT_START_OPTIONS``; metabolic costs ``METABOLIC_HOT_START_OPTIONS``,
  their excitations recomputed through the exact dynamics; compliant tendons a larger one,
  ``COMPLIANT_HOT_START_OPTIONS``). (METHOD.md's prototype measured IPOPT's warm-start mode at 154
  iterations, with multipliers it does not describe.)
* a metabolic term as the epigraph of OpenSim's piecewise rate (``physinv.solver.metabolic_epigraph``:
  per sample and muscle the floored heat rate and/or Umberger's A^0.6 as variables, the model's
  maxima as inequality rows and bounds), not as a smoothed expression.

The decision vector is ``Phase2.layout`` (``physinv.solver.layout``); the objective's terms are
``physinv.terms.TERMS`` in CasADi (``CASADI``); process-wide runtime settings (BLAS threads, the C
heap) are ``physinv.solver.runtime``. What each option was measured to buy: docs/solver_tuning.md
("Phase II").
"""
from __future__ import annotations

import re
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from physinv.errors import PhysinvInputError
from physinv.objective import objective_terms
from physinv.physiology import discretization
from physinv.physiology.contraction import (compliant_dynamics_residual, evaluable_lengths, simulate_compliant,
                                            tendon_force_integration_residual, tendon_rates, tendon_scheme)
from physinv.solver.metabolic_epigraph import MetabolicEpigraphVariables
from physinv.problem import moment_sum
from physinv.solver.excitation_state import ExcitationState
from physinv.solver.layout import TENDON_FORCE_RATE_SCALE, Solution
from physinv.solver.runtime import heap_reused, single_threaded_casadi_blas, stdout_silenced
from physinv.solver.transcription import INITIAL_CONDITIONS, InitialCondition, Transcription
from physinv.status import Phase, PhaseReport, Status, from_ipopt
from physinv.terms import NUMPY as NUMPY_LANGUAGE
from physinv.terms import TERMS, Language, Quantities

IPOPT_TOLERANCES: dict[str, dict[str, float]] = {
    "default": {"tol": 1e-8, "constr_viol_tol": 1e-9},
    "precise": {"tol": 1e-8, "constr_viol_tol": 1e-9},
}
"""IPOPT's convergence tolerances, default and ``precise``: the same, by measurement
(benchmarks/results/tolerances.json). Looser ones save 2–6 of 33–105 iterations but move the
objective of the MocoInverse cost on the 3-D walking grid by 2.6e-5 (tol 1e-7), 8.5e-5 (3e-7)
and 2.9e-4 (1e-6) relative, outside the 1e-5 bound; the stress costs stayed within 4e-6."""
DEFAULT_IPOPT_OPTIONS: dict[str, Any] = {
    **IPOPT_TOLERANCES["precise"],
    "acceptable_tol": 1e-5,
    "max_iter": 3000,
    "linear_solver": "mumps",
    "mumps_mem_percent": 20,
    "min_refinement_steps": 0,
    "print_level": 0,
    "sb": "yes",
}
"""IPOPT's options for Phase II, every cost. ``mumps_mem_percent`` 20: IPOPT's default 1000 makes MUMPS
allocate and touch 11× its estimated workspace at every factorization (~23 000 page faults per
solve of one walking leg); IPOPT doubles it by itself whenever MUMPS asks for more. It changes no
iterate (same iterations and objectives to the last digit, metabolic costs included).
``min_refinement_steps`` 0: no forced iterative refinement of every step (IPOPT still refines a step
whose residual ratio exceeds ``residual_ratio_max``); measured on the effort costs before (module
docstring). It was left out for metabolic costs while their smoothed Phase II wandered for hundreds
of iterations and any rounding change moved the path (synthetic 8-muscle umberger2003: 3000
iterations instead of 2229); with the epigraph form (``physinv.solver.metabolic_epigraph``) it
changes no iterate there (the same iterations and objectives, to the printed digits, for the three
metabolic models on the synthetic problems and gait10dof18musc)."""
HOT_START_OPTIONS: dict[str, Any] = {"mu_init": 1e-3}
"""From the Phase I optimum a smaller initial barrier parameter saves iterations (walking, right
leg, stress cost: 19 instead of 23; smaller bound_push/mu_init such as 1e-6 cost 26–50). The primal
hot start's options: a warm start from Phase I's multipliers uses ``WARM_START_OPTIONS`` instead."""
MUMPS_OPTIONS: dict[str, Any] = {"mumps_permuting_scaling": 0, "mumps_pivot_order": 0, "mumps_scaling": 0}
"""MUMPS without its maximum-weight matching (ICNTL(6) 0) ordered by AMD (ICNTL(7) 0, at every
size) and without scaling (ICNTL(8) 0: every variable and row is O(1) already): the matching makes
MUMPS order the KKT matrix compressed into 2×2 pivot pairs, which fills (4× the flops at 114
samples) and grows superlinearly in the trial length. Measured: docs/solver_tuning.md."""
EFFORT_IPOPT_OPTIONS: dict[str, Any] = {"min_refinement_steps": 0}
"""Added when the cost has no metabolic term: no forced iterative refinement of every step (IPOPT
still refines a step whose residual ratio exceeds ``residual_ratio_max``). Not measured for metabolic costs
(when their rate was smoothed, the indefinite Phase II wandered for hundreds of iterations and
any rounding change moved the path)."""
EFFORT_HOT_START_OPTIONS: dict[str, Any] = {"constr_mult_init_max": 0}
"""Added to a hot start when the cost has no metabolic term: the constraint multipliers start at
zero instead of IPOPT's least-squares estimate (one more factorization, of another matrix, with its
own symbolic analysis): same iterations and objectives on the problems above."""
WARM_START_OPTIONS: dict[str, Any] = {"warm_start_init_point": "yes", "mu_init": 1e-5, "warm_start_bound_push": 1e-4,
                                      "warm_start_mult_bound_push": 1e-2}
"""Replace ``HOT_START_OPTIONS`` and ``EFFORT_HOT_START_OPTIONS`` when Phase II is warm-started with
Phase I's multipliers (``Phase2.warm_start``): IPOPT starts from them instead of zero constraint
multipliers and unit bound multipliers, so a smaller barrier parameter fits; the start is pushed
1e-4 into the bounds and the bound multipliers at least 1e-2 from zero (IPOPT's defaults 1e-3, 1e-3:
a few iterations more over the measured problems; grid and numbers in the module docstring)."""
METABOLIC_HOT_START_OPTIONS: dict[str, Any] = {"mu_init": 1e-4}
"""Replace ``EFFORT_HOT_START_OPTIONS`` when the cost has a metabolic term (any model, alone or mixed;
the start's excitations are then recomputed from Phase I's activations through the exact dynamics,
``implied_excitations``, as the warm start does). At IPOPT's default μ = 1e-3 each active row of the
metabolic epigraph holds its muscle's rate 0.1–2 W/kg above the optimum (the size of the 1 W/kg
heat floor), so those barrier problems are far from the metabolic optimum. Measured:
docs/solver_tuning.md, "METABOLIC_HOT_START_OPTIONS"."""
COMPLIANT_HOT_START_OPTIONS: dict[str, Any] = {"mu_init": 1e-1}
"""Replace ``HOT_START_OPTIONS``' barrier parameter when compliant tendons are states (their start is
Phase I's tendon forces, not a feasible point of the exact contraction): IPOPT iterations per block
from 1e-3 to 1e-1 on hamner_running (``--tendon-compliance auto``) 87/71 -> 58/42, GC5 ss1 29 -> 25,
moco3dwalking all compliant 26/26 -> 28/28 (docs/solver_tuning.md, "Compliant tendons")."""


def _sparse_dm(m: Any) -> Any:
    """CasADi DM of a scipy sparse matrix, same pattern and values (``ca.DM(csc)`` converts through
    SWIG element by element: 17 ms for the 570 × 4560 equilibrium matrix of one leg, this 2 ms)."""
    import scipy.sparse as sp

    m = sp.csc_matrix(m)
    m.sort_indices()
    return ca.DM(ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist()), m.data)


class CasadiLanguage(Language):
    """Terms as CasADi expressions (``physinv.terms.Language``)."""

    name = "casadi"

    def wsum(self, w: np.ndarray, x: Any, p: int) -> Any:
        if p == 1:
            return ca.dot(ca.DM(w), x)
        return ca.dot(ca.DM(w), x**2) if p == 2 else ca.dot(ca.DM(w), ca.fabs(x) ** p)

    def matmul(self, M: Any, x: Any) -> Any:
        return ca.mtimes(_sparse_dm(M), x)

    def take(self, x: Any, index: np.ndarray) -> Any:
        return x[np.asarray(index).tolist()]

    def matrix(self, x: Any, rows: int, columns: int) -> Any:
        return ca.reshape(x, columns, rows).T

    def flat(self, X: Any) -> Any:
        return ca.vec(X.T)


CASADI = CasadiLanguage()


_CHECKED_IPOPT_OPTIONS: set[tuple] = set()


def check_ipopt_options(options: dict[str, Any]) -> None:
    """Raise :class:`PhysinvInputError` naming every IPOPT option (name, type or value) IPOPT rejects.

    IPOPT itself is the judge: each option is passed to a one-variable program, which CasADi
    builds (and IPOPT checks) in milliseconds; what IPOPT prints about it is kept off the console.
    """
    key = tuple(sorted((k, repr(v)) for k, v in (options or {}).items()))
    if key in _CHECKED_IPOPT_OPTIONS:
        return
    x = ca.MX.sym("x")
    bad = []
    for name, value in (options or {}).items():
        try:
            with stdout_silenced():
                ca.nlpsol("ipopt_option_check", "ipopt", {"x": x, "f": x**2},
                          {"ipopt": {"print_level": 0, "sb": "yes", name: value}, "print_time": False})
        except RuntimeError as exc:
            reason = re.sub(r"^.*?\.cpp:\d+:\s*", "", str(exc).strip().splitlines()[-1]).rstrip(".")
            bad.append(f"{name}={value!r} ({reason})")
    if bad:
        raise PhysinvInputError(f"IPOPT rejected option(s) {'; '.join(bad)}: check the names and values against "
                                "IPOPT's options reference (--ipopt-option KEY=VALUE)")
    _CHECKED_IPOPT_OPTIONS.add(key)


Phase2Solution = Solution
"""A Phase II optimum (``physinv.solver.layout.Solution``; ``x`` in ``Phase2.layout``)."""


IMPLIED_ACTIVATION_FLOOR = -0.1
"""Lower bound of a(k), k ≥ 1, of muscles whose excitation floor is 0, with an effort cost and
backward Euler: a(k) = a(k−1) + ts·rate(a(k), u(k)) with rate = (u − a)·c, c > 0 (every model
here) makes a(k) a convex combination of a(k−1) and u(k), so u ≥ 0 implies a ≥ 0 and the bound
a ≥ 0 is redundant at any solution; kept at 0 it is nearly active wherever an excitation rests at
0 and costs iterations. −0.1 lies above DeGrooteFregly's −1/3, where its rate constant fails
(models with a floor above it keep 0). Metabolic costs keep 0. Measured: docs/solver_tuning.md."""
class Phase2:
    """The compiled nonlinear program of one block; ``solve(x0)`` may be called repeatedly."""

    def __init__(self, tr: Transcription, activation_model: Any, *, scheme: str = discretization.DEFAULT_SCHEME,
                 initial: InitialCondition = "steady", ipopt_options: dict[str, Any] | None = None,
                 contraction: str = "affine", precise: bool = False) -> None:
        if initial not in INITIAL_CONDITIONS:
            raise PhysinvInputError(f"initial condition must be one of {INITIAL_CONDITIONS}, got {initial!r}")
        if contraction not in ("auto", "affine", "exact"):
            raise PhysinvInputError(f"contraction must be 'auto', 'affine' or 'exact', got {contraction!r}")
        t0 = time.perf_counter()
        self.tr, self.model, self.scheme, self.initial = tr, activation_model, scheme, initial
        K, J, A = tr.K, tr.J, tr.A
        # Exact contraction: compliant muscles get their normalized tendon force F~T and its rate
        # as variables with the implicit fiber–tendon equilibrium of De Groote et al. (2016);
        # rigid tendons are exactly affine already. The transcription names them (``tendon``);
        # a transcription without any takes the problem's compliant muscles.
        if contraction == "affine":
            self.compliant = np.zeros(0, int)
        elif tr.tendon.size:
            self.compliant = np.asarray(tr.tendon, int)
        else:
            self.compliant = np.flatnonzero(~np.asarray(tr.problem.muscles.ignore_tendon_compliance, bool))
            tr = self.tr = replace(tr, tendon=self.compliant)
        Jc = self.compliant.size
        self.contraction = "exact" if Jc else "affine"
        self.tendon_scheme = tendon_scheme(scheme)
        layout = tr.layout(compliant=Jc)
        # models whose activation is a static map of a calcium state: that state (and Hatze's
        # recruitment) join the variables, a = map(state) (physinv.solver.excitation_state)
        self.excitation_state = ExcitationState.of(activation_model, tr.problem)
        if self.excitation_state is not None:
            layout = self.excitation_state.layout(layout, K, J)
        # The metabolic term's epigraph variables (the smooth form of its maxima: MetabolicEpigraphVariables)
        self.metabolic = MetabolicEpigraphVariables(tr.weights.metabolic, K, J) if tr.weights.metabolic else None
        if self.metabolic:
            layout = layout.with_segment("met", self.metabolic.n // J, J)
        self.layout = layout
        self.nx = layout.size
        # IPOPT's variables are the quantities divided by their scale (``Quantity.scale``: dF~T/dt / 10)
        self.scale = layout.scales()
        xi = ca.MX.sym("x", self.nx)
        x = xi if np.all(self.scale == 1.0) else ca.DM(self.scale) * xi
        v = layout.split(x)
        a, u = v["a"], v["u"]
        c = v.get("c")
        L = CASADI
        # [K, J] views of the flat sample-major vectors: row k = sample k, so per-muscle
        # parameters broadcast along the last axis as in numpy.
        aK, uK = L.matrix(a, K, J), L.matrix(u, K, J)
        if activation_model is None:  # no activation dynamics: a = u at every sample (no initial condition)
            state = a
            g = [a - u]
        else:
            state = a if self.excitation_state is None else v["g"]  # what the dynamics move
            sK = L.matrix(state, K, J)
            dyn = discretization.residual(activation_model, scheme, sK[:-1, :], sK[1:, :], uK[:-1, :], uK[1:, :],
                                          tr.problem.sample_period)
            g = [L.flat(dyn)]  # sample-major, like the variables
            if self.excitation_state is not None:
                g.append(self.excitation_state.output_residual(v, L, K, J))
            if scheme in discretization.HELD_SCHEMES:  # u(K-1) acts on nothing: hold it
                g.append(u[(K - 1) * J:] - u[(K - 2) * J:(K - 1) * J])
        parts = tr.force_normalized_parts()
        off, slope = parts.offset, parts.slope
        eq_a, rhs = tr.eq_a, tr.eq_rhs
        force_n = ca.DM(off) + ca.DM(slope) * a
        if Jc:
            rows = tr.tendon_rows
            eq_a, rhs = rows.eq_a, rows.rhs
            ft = v["ft"]
            force_n = ca.DM(off * rows.keep) + ca.DM(slope * rows.keep) * a + ca.mtimes(_sparse_dm(rows.force_map), ft)
            g += self._tendon_rows(aK, ft, v["dft"])
        eq = ca.mtimes(_sparse_dm(eq_a), a) - ca.DM(rhs)
        if Jc:
            eq = eq + ca.mtimes(_sparse_dm(rows.eq_f), ft)
        if A:
            eq = eq + ca.mtimes(_sparse_dm(tr.eq_c), c)
        g.append(eq)
        if tr.synergies is not None:  # a = W·syn at every sample
            g.append(a - ca.mtimes(_sparse_dm(tr.synergy_map), v["syn"]))
        if activation_model is None:
            pass  # a = u already ties every sample
        elif initial == "steady":  # (the calcium states at rest under u(0) are u(0) too)
            g.append(state[:J] - u[:J])
        elif initial == "periodic":
            g.append(state[:J] - state[(K - 1) * J:])
        self.n_dyn = (K - 1) * J
        self.n_eq = K * tr.N
        w = tr.weights
        n_equal = sum(int(gi.shape[0]) for gi in g)
        # The metabolic term's power is the epigraph's (exact at the optimum), its rows ≥ 0 after the others.
        met, met_g = self.metabolic.build(uK, aK, v["met"]) if self.metabolic else (None, ca.DM(0, 1))
        q = Quantities(L, K, J, a, u, c, v.get("s"), force_n, {} if met is None else {"metabolic": met},
                       ft=v.get("ft"), dft=v.get("dft"), tendon_columns=Jc)
        # Constraints the terms add (the EMG band): lo ≤ expression ≤ hi rows after the equalities.
        bounded = [b for name, d in w.terms.items() for b in TERMS[name].constraints(d, q)]
        g += [b.expression for b in bounded]
        terms = objective_terms(w, q)
        self._terms = terms  # the CasADi expressions, for ``term_values``
        f = sum(terms.values())
        gg = ca.vertcat(*g, met_g)
        self.ng = int(gg.shape[0])
        n_met_g = int(met_g.shape[0])
        self.lbg = np.concatenate([np.zeros(n_equal), *(b.lower for b in bounded), np.zeros(n_met_g)])
        self.ubg = np.concatenate([np.zeros(n_equal), *(b.upper for b in bounded), np.full(n_met_g, np.inf)])
        opts = {**DEFAULT_IPOPT_OPTIONS, **IPOPT_TOLERANCES["precise" if precise else "default"], **MUMPS_OPTIONS}
        self.effort = w.metabolic is None
        if self.effort:
            opts.update(EFFORT_IPOPT_OPTIONS)
        check_ipopt_options(ipopt_options or {})
        opts.update(ipopt_options or {})
        self.ipopt_options = opts
        self._user_options = dict(ipopt_options or {})  # win over HOT_START_OPTIONS too
        self._x = xi
        self._nlp = {"x": xi, "f": f, "g": gg}
        self._solvers: dict[tuple, Any] = {}
        self.lbx, self.ubx = tr.bounds_of(layout, {"met": self.metabolic.bounds()} if self.metabolic else None)
        if (self.effort and scheme == "backward_euler" and activation_model is not None
                and activation_model.activation_floor < IMPLIED_ACTIVATION_FLOOR):
            # a(k) ≥ 0 is implied where the excitation floor is 0 (see IMPLIED_ACTIVATION_FLOOR)
            b = tr.bounds()
            zero = b["u"][0] <= 0.0
            zero[:J] = False  # a(0): its own bound (the initial condition need not imply it)
            self.lbx[layout["a"].slice] = np.where(zero, IMPLIED_ACTIVATION_FLOOR, b["a"][0])
        self.build_s = time.perf_counter() - t0

    def _tendon_rows(self, aK: Any, ft: Any, dft: Any) -> list[Any]:
        """The compliant muscles' equality rows: the fiber–tendon equilibrium of De Groote et al. (2016)
        (not at slack samples, whose F~T its bounds fix at 0), the tendon force's integration (in units
        of the rate's scale, so the rows are O(1) like the variables), and the initial condition."""
        tr, cols, initial = self.tr, self.compliant, self.initial
        K, Jc = tr.K, self.compliant.size
        L = CASADI
        ftK, dftK = L.matrix(ft, K, Jc), L.matrix(dft, K, Jc)
        p = tr.problem
        sub = p.muscles.subset(cols)
        lmt_c, slack = evaluable_lengths(sub, np.asarray(p.lmt)[:, cols])
        res = L.flat(compliant_dynamics_residual(sub, aK[:, cols.tolist()], ftK, dftK, lmt_c,
                                                 np.asarray(p.vmt)[:, cols], tr.curves))
        g = [res if not slack.any() else res[np.flatnonzero(~slack.ravel()).tolist()]]
        g.append(L.flat(tendon_force_integration_residual(ftK, dftK, p.sample_period, self.tendon_scheme))
                 / TENDON_FORCE_RATE_SCALE)
        if initial == "steady":  # static fiber–tendon equilibrium at t0
            g.append(dft[:Jc] / TENDON_FORCE_RATE_SCALE)
        elif initial == "periodic":
            g.append(ft[:Jc] - ft[(K - 1) * Jc:])
        return g

    def initial_tendon_force(self, a0: np.ndarray, ft0: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Start values of F~T and dF~T/dt [K, Jc] of the compliant muscles: ``ft0`` (Phase I's tendon
        states) where given, else the exact compliant dynamics simulated along the activations a0
        (``simulate_compliant``, the tendon scheme, from static equilibrium); the rates from the
        forces by the tendon scheme (0 at t0)."""
        tr, cols = self.tr, self.compliant
        K, Jc, ts = tr.K, cols.size, tr.problem.sample_period
        lo, hi, _ = tr.tendon_force_bounds
        if ft0 is None or np.size(ft0) != K * Jc or not np.all(np.isfinite(ft0)):
            p = tr.problem
            a = np.clip(np.reshape(a0, (K, tr.J))[:, cols], 0.0, 1.0)
            ft, dft = simulate_compliant(p.muscles.subset(cols), a, np.asarray(p.lmt)[:, cols],
                                         np.asarray(p.vmt)[:, cols], ts, scheme=self.tendon_scheme, curves=tr.curves)
            return {"ft": ft, "dft": dft}
        ft = np.clip(np.reshape(ft0, (K, Jc)), lo, hi)
        return {"ft": ft, "dft": tendon_rates(ft, ts, self.tendon_scheme)}

    def force(self, x: np.ndarray) -> np.ndarray:
        """[K, J] musculotendon force (N) at a solution vector."""
        if not self.compliant.size:
            return self.tr.force(self.layout.take(x, "a"))
        return self.tr.force_with_tendon(self.layout.take(x, "a"), self.layout.take(x, "ft"))

    def _solver(self, extra: dict[str, Any]) -> Any:
        key = tuple(sorted(extra.items()))
        if key not in self._solvers:
            single_threaded_casadi_blas()
            opts = {**self.ipopt_options, **extra}
            # no_nlp_grad: CasADi's post-solve gradient function (for multipliers Phase II never
            # reads) is not built: creation 0.040 instead of 0.046 s CPU per walking leg, same iterates.
            self._solvers[key] = ca.nlpsol("phase2", "ipopt", self._nlp,
                                           {"ipopt": opts, "print_time": False, "error_on_fail": False,
                                            "no_nlp_grad": True})
        return self._solvers[key]

    @property
    def warm_startable(self) -> bool:
        """Whether Phase I's multipliers can start this program (``warm_start``): an effort cost,
        backward Euler, affine contraction, no EMG term, and every excitation's lower bound above 0.

        With a zero excitation floor activations reach their own bound 0 where the excitations rest
        at theirs; Phase I has no activation bounds there (implied by the excitations'), Phase II
        splits the multiplier between both bounds, and Phase I's were a poor start: the gc5 ss1 trial
        imported with the zero floor (``excitation_floor`` auto) took 24 instead of 22 iterations
        (docs/solver_tuning.md)."""
        K, J = self.tr.K, self.tr.J
        return (self.effort and self.scheme == "backward_euler" and not self.compliant.size and self.model is not None
                and self.tr.weights.emg is None and bool(np.all(self.lbx[K * J: 2 * K * J] > 0)))

    def implied_excitations(self, a0: np.ndarray, u0: np.ndarray) -> np.ndarray:
        """[K*J] excitations u0 with u(k ≥ 1) recomputed from the activations a0 through the exact
        dynamics (backward Euler or trapezoidal; clipped to [0, 1]; u(0) kept): with them a0 meets the
        exact dynamics (without activation dynamics, a = u: a0 itself)."""
        tr = self.tr
        K, J = tr.K, tr.J
        if self.model is None:
            return np.asarray(a0, float).ravel().copy()
        aK = np.asarray(a0, float).reshape(K, J)
        u = np.asarray(u0, float).reshape(K, J).copy()
        u[1:], _ = discretization.implied_excitation(self.model, self.scheme, aK[:-1], aK[1:], u[:-1],
                                                     tr.problem.sample_period)
        return u.ravel()

    def warm_start(self, a0: np.ndarray, u0: np.ndarray, multipliers: dict[str, np.ndarray]
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(u0, lam_g0, lam_x0): the start's excitations made consistent with the exact dynamics and
        Phase I's multipliers (``Phase1Solution.multipliers``) mapped onto this program's rows; None
        when they do not fit this program (another layout, non-finite values).

        The excitations are recomputed from Phase I's activations through the exact backward-Euler
        dynamics (u(k+1) with a(k+1) = a(k) + ts·rate(a(k+1), u(k+1)), clipped to [0, 1]; u(0) kept),
        so the start satisfies equilibrium and dynamics. Phase I's equilibrium, initial-condition
        and bound multipliers are the same rows and bounds here. Its dynamics rows C a = D u are not:
        their multipliers λ_k here are chosen so that both programs' dynamics rows contribute the same
        gradient in u, λ_k ∂g_k/∂u(k+1) = (Σ λ ∂g/∂u)_I(k+1) (backward Euler: row k holds u(k+1) only).
        """
        tr = self.tr
        K, J = tr.K, tr.J
        ts = tr.problem.sample_period
        needed = ("dynamics_u", "equilibrium", "a", "u") + (("initial",) if self.initial != "free" else ())
        if not all(k in multipliers for k in needed):
            return None
        aK = np.asarray(a0, float).reshape(K, J)
        u = self.implied_excitations(a0, u0).reshape(K, J)
        du = -ts * np.asarray(self.model.d_rate_du(aK[1:], u[1:]), float).ravel()  # ∂g_k/∂u(k+1)
        dyn_u = multipliers["dynamics_u"][J:]
        lam_dyn = np.divide(dyn_u, du, out=np.zeros_like(dyn_u), where=np.abs(du) > 1e-12)
        parts = [lam_dyn, multipliers["equilibrium"]]
        if self.initial != "free":
            parts.append(multipliers["initial"])
        lam_g = np.concatenate(parts)
        if lam_g.size != self.ng or set(self.layout.names) - {"a", "u", "c"}:
            return None
        lam_x = self.layout.pack({k: multipliers[k] for k in ("a", "u", "c") if k in self.layout})
        out = u.ravel(), lam_g, lam_x
        return out if all(np.all(np.isfinite(v)) for v in out) else None

    def solve(self, a0: np.ndarray, u0: np.ndarray, c0: np.ndarray | None = None, *, hot: bool = True,
              time_limit_s: float | None = None, max_iter: int | None = None,
              s0: np.ndarray | None = None, multipliers: dict[str, np.ndarray] | None = None,
              ft0: np.ndarray | None = None, syn0: np.ndarray | None = None) -> Solution:
        """Solve from the start (a0, u0, c0) (flat), EMG scales s0 (default mid-bounds, geometric) and
        the compliant muscles' tendon forces ft0 (flat [K*Jc], e.g. Phase I's; default
        ``initial_tendon_force``), the synergy activations syn0 (flat [K*G], default 0);
        ``hot`` uses the hot-start IPOPT options; ``multipliers`` (Phase I's, ``Phase1Solution``)
        warm-start a hot start where ``warm_startable`` (``warm_start``, ``WARM_START_OPTIONS``)."""
        tr = self.tr
        K, A = tr.K, tr.A
        c0 = np.zeros(K * A) if c0 is None else np.asarray(c0, float)
        started = (self.warm_start(a0, u0, multipliers)
                   if hot and multipliers is not None and self.warm_startable else None)
        warm = started is not None  # else the primal hot start
        lam: dict[str, np.ndarray] = {}
        if warm:
            u0, lam = started[0], {"lam_g0": started[1], "lam_x0": started[2]}
        elif hot and self.metabolic and self.scheme in ("backward_euler", "trapezoidal"):
            u0 = self.implied_excitations(a0, u0)  # on the exact dynamics, as the warm start (METABOLIC_HOT_START_OPTIONS)
        parts = {"a": a0, "u": u0, "c": c0 if A else None}
        if self.excitation_state is not None:
            parts.update(self.excitation_state.start(a0, u0, self.scheme, tr.problem.sample_period))
        if self.compliant.size:
            parts.update(self.initial_tendon_force(np.ravel(a0), ft0))
        if syn0 is not None and np.size(syn0) and "syn" in self.layout:
            parts["syn"] = syn0
        if self.metabolic:
            parts["met"] = self.metabolic.start(a0, u0)
        if s0 is not None and np.size(s0) and np.all(np.isfinite(s0)):
            parts["s"] = s0  # else the EMG term's own start (``Transcription.start_of``)
        x0 = np.clip(tr.start_of(self.layout, parts), self.lbx, self.ubx)
        hot_options = dict(WARM_START_OPTIONS) if warm else {
            **HOT_START_OPTIONS, **(EFFORT_HOT_START_OPTIONS if self.effort else METABOLIC_HOT_START_OPTIONS),
            **(COMPLIANT_HOT_START_OPTIONS if self.compliant.size else {})}
        extra: dict[str, Any] = {k: v for k, v in hot_options.items() if k not in self._user_options} if hot else {}
        if time_limit_s is not None:
            extra["max_wall_time"] = float(time_limit_s)
        if max_iter is not None:
            extra["max_iter"] = int(max_iter)
        t_build = time.perf_counter()
        message = ""
        try:
            solver = self._solver(extra)
            build = time.perf_counter() - t_build
            w0, c0t = time.perf_counter(), time.process_time()
            sc = self.scale
            with heap_reused():
                sol = solver(x0=x0 / sc, lbx=self.lbx / sc, ubx=self.ubx / sc, lbg=self.lbg, ubg=self.ubg, **lam)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0t
            stats = solver.stats()
            raw = str(stats.get("return_status", "unknown"))
            iters = int(stats.get("iter_count", 0))
            xs = np.asarray(sol["x"]).ravel() * sc
            fval = float(sol["f"])
        except Exception as exc:  # CasADi/IPOPT raised: report, do not crash the caller
            build = time.perf_counter() - t_build
            wall = cpu = 0.0
            raw, iters, message = "NonIpopt_Exception_Thrown", 0, f"{type(exc).__name__}: {exc}"
            xs, fval = np.full(self.nx, np.nan), float("nan")
        status = from_ipopt(raw)
        if not np.all(np.isfinite(xs)):
            status = Status.ERROR if status.success else status
        report = PhaseReport(
            phase=Phase.PHASE2, status=status, solver_status=raw, message=message, iterations=iters,
            wall_s=wall, cpu_s=cpu, build_s=self.build_s + build, n_variables=self.nx, n_constraints=self.ng,
            objective=fval if status.success else float("nan"),
            details={"scheme": self.scheme, "initial": self.initial, "hot_start": hot, "warm_start": warm,
                     "tol": self.ipopt_options["tol"],
                     "activation_model": type(self.model).__name__ if self.model is not None else "none (a = u)", "contraction": self.contraction},
        )
        return Solution(self.layout, xs, self.force(xs).ravel(), report)

    def contraction_residual(self, x: np.ndarray) -> np.ndarray:
        """[2K−1, Jc] fiber–tendon equilibrium residual (units of Fmax; 0 at slack samples) and the
        tendon-force integration residual times ts of the compliant muscles (empty when affine)."""
        tr, cols = self.tr, self.compliant
        if not cols.size:
            return np.zeros((tr.K, 0))
        K, J, Jc = tr.K, tr.J, cols.size
        take = lambda name, n: self.layout.take(x, name).reshape(K, n)  # noqa: E731
        a, ft, dft = take("a", J)[:, cols], take("ft", Jc), take("dft", Jc)
        p = tr.problem
        sub = p.muscles.subset(cols)
        lmt_c, slack = evaluable_lengths(sub, np.asarray(p.lmt)[:, cols])
        eq = np.where(slack, 0.0, compliant_dynamics_residual(sub, a, ft, dft, lmt_c, np.asarray(p.vmt)[:, cols],
                                                              tr.curves))
        ts = p.sample_period  # the integration residual times ts: in units of Fmax like the equilibrium's
        return np.vstack([np.asarray(eq), ts * tendon_force_integration_residual(ft, dft, ts, self.tendon_scheme)])

    def term_values(self, x: np.ndarray) -> dict[str, float]:
        """The objective's terms as this program computes them (its CasADi expressions) at a solution
        vector ``x`` (``Phase2.layout``): a check that every back end evaluates a term alike."""
        if not hasattr(self, "_term_function"):
            self._term_function = ca.Function("phase2_terms", [self._x], list(self._terms.values()))
        return {k: float(v) for k, v in zip(self._terms, self._term_function(np.asarray(x, float) / self.scale))}

    def dynamics_residual(self, a: np.ndarray, u: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        """[K−1, J] residual of the exact discretized activation dynamics at a numeric point ([K, J] a − u
        without activation dynamics); for a
        model with an output map (``excitation_state``) the dynamics of its state (from the solution
        vector ``x``, required then) and, in K more rows, the output map's residual."""
        tr = self.tr
        A_ = np.asarray(a).reshape(tr.K, tr.J)
        U_ = np.asarray(u).reshape(tr.K, tr.J)
        if self.model is None:  # no activation dynamics: a − u
            return A_ - U_
        if self.excitation_state is None:
            return np.asarray(discretization.residual(self.model, self.scheme, A_[:-1], A_[1:], U_[:-1], U_[1:],
                                                      tr.problem.sample_period))
        if x is None:
            raise PhysinvInputError(f"{type(self.model).__name__}: the dynamics residual needs the solution vector x "
                                    "(its calcium state)")
        v = {k: np.asarray(val) for k, val in self.layout.split(np.asarray(x, float)).items()}
        G = v["g"].reshape(tr.K, tr.J)
        dyn = np.asarray(discretization.residual(self.model, self.scheme, G[:-1], G[1:], U_[:-1], U_[1:],
                                                 tr.problem.sample_period))
        return np.vstack([dyn, self.excitation_state.output_residual(v, NUMPY_LANGUAGE, tr.K, tr.J).reshape(tr.K, tr.J)])
