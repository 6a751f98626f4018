"""solve(problem, settings) -> Result: blocks → identify → Phase I → Phase II → merged result.

Each block runs on its own (in parallel processes when it pays): transcription (shared matrices),
identification of the linear activation model at the problem's rate (cached per time constants),
Phase I (cvxpy/Clarabel), Phase II hot-started from it (CasADi/IPOPT), optionally the classical
inverse on the same transcription. Every outcome is checked numerically afterwards (equilibrium
in N·m, discretized dynamics, bounds) with the same equations the solvers used.
"""
from __future__ import annotations

import platform
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from physinv.cores import cores_available, free_cores
from physinv.emg_tracking import emg_active, scales_of
from physinv.objective import objective_data
from physinv.physiology import discretization
from physinv.problem import Problem, moment_sum
from physinv.result import BOUND_TOL, BlockResult, Result
from physinv.settings import Settings
from physinv.solver.blocks import Block
from physinv.solver.classical import solve_classical
from physinv.solver.emg_summary import effort_objective, tracking_summary
from physinv.solver.metabolics import result_metabolics
from physinv.solver.mso import solve_mso
from physinv.solver.parallel import BlockPool
from physinv.solver.phase1 import diagnose_infeasibility
from physinv.solver.prepare import PreparedBlock, prepare
from physinv.solver.layout import Solution
from physinv.solver.transcription import Transcription, evaluate
from physinv.status import FINAL_ORDER, Phase, PhaseReport, Status

ELASTIC_PENALTY = 1e4
"""Weight of the squared equilibrium slack of the elastic Phase I used as a hot start when the
strict Phase I is infeasible (slack in units of each dof's peak moment)."""

PARALLEL_MIN_MUSCLE_SAMPLES = 4000
"""'auto' parallelism: blocks run in processes when two or more have at least this many J·K and at
least two cores are free (`physinv.cores.free_cores`). The demo's legs (40 muscles × 114 samples =
4560) pay: ``physinv demo --parallel true`` 2.18 s wall (median of 5, 3.2 s CPU) against
``--parallel false`` 2.51 s (2.8 s CPU), alternating on an idle 2-core machine."""


@dataclass
class BlockOutcome:
    """A solved block: each phase's solution and the BlockResult (picklable); ``tendon_columns``: the
    block's muscles whose tendon force is a state (``PreparedBlock.tendon_columns``)."""

    result: BlockResult
    solutions: dict[Phase, Solution]
    tendon_columns: np.ndarray = field(default_factory=lambda: np.zeros(0, int))


def _phase1(blk: PreparedBlock, sols: dict[Phase, Solution]) -> tuple[Solution, list[dict[str, Any]], dict[str, list[float]]]:
    """Identification + Phase I; returns (hot start, identification runs, infeasible dofs)."""
    settings, tr = blk.settings, blk.transcription
    lin_models, runs, ident_s = blk.identified()
    ph1 = blk.phase1().solve(time_limit_s=settings.time_limit_s)
    ph1.report.details["identification_s"] = ident_s
    sols[Phase.PHASE1] = ph1
    hot, infeasible = ph1, {}
    if blk.tendon is not None:
        ph1.report.details["tendon_identification"] = blk.tendon.summary(tr.problem.muscle_names)
    if ph1.report.status is Status.INFEASIBLE:
        infeasible = diagnose_infeasibility(tr, lin_models, initial=settings.initial, tendon=blk.tendon)
        hot = blk.phase1(elastic=ELASTIC_PENALTY).solve(time_limit_s=settings.time_limit_s)
        ph1.report.details["elastic_hot_start"] = hot.report.status.value
        ph1.report.details["elastic_max_slack_Nm"] = hot.report.details.get("elastic_max_slack_Nm")
        hot.report.phase = Phase.ELASTIC
        sols[Phase.ELASTIC] = hot  # written as the result when the strict phases fail
    return hot, [r.to_dict() for r in runs], infeasible


def _phase2(blk: PreparedBlock, hot: Solution, sols: dict[Phase, Solution]) -> Any:
    ph2_problem, time_limit_s = blk.phase2(), blk.settings.time_limit_s
    if hot.report.success:
        ph2 = ph2_problem.solve(hot.a, hot.u, hot.c, hot=True, time_limit_s=time_limit_s, s0=hot.s,
                                multipliers=hot.multipliers, ft0=hot["ft"] if hot["ft"].size else None,
                                syn0=hot["syn"])
        if hot.report.details.get("elastic_max_slack_Nm") is not None:
            ph2.report.details["start"] = "elastic Phase I (strict Phase I infeasible)"
    else:  # no hot start to be had: start mid-bounds and say so
        lo, hi = ph2_problem.lbx, ph2_problem.ubx
        with np.errstate(invalid="ignore"):  # inf + -inf where a bound is open: replaced by 0 here
            mid = ph2_problem.layout.split(np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0))
        ph2 = ph2_problem.solve(mid["a"], mid["u"], mid.get("c"), hot=False, time_limit_s=time_limit_s)
        ph2.report.details["start"] = "mid-bounds (Phase I failed)"
    sols[Phase.PHASE2] = ph2
    return ph2_problem


def final_phase(phases: Any, reports: dict[str, PhaseReport] | None = None) -> Phase:
    """The phase whose solution is the result: the first of ``FINAL_ORDER`` that ran; but the
    elastic Phase I (equilibrium slack penalized, see `ELASTIC_PENALTY`) when the strict problem is
    infeasible and that phase failed, so an infeasible block still gets its nearest solution."""
    key = next(p for p in FINAL_ORDER if p in phases)
    if reports is not None and Phase.ELASTIC in phases and not reports[key].success and reports[Phase.ELASTIC].success:
        return Phase.ELASTIC
    return key


def with_synergies(blk: PreparedBlock) -> tuple[PreparedBlock, dict[str, Any]] | BlockOutcome:
    """The block with synergy weights W (``Settings.synergies``) from non-negative factorization of its
    activations solved without synergies (``physinv.solver.synergies.nmf``), and a record of it (the
    reference solve's phases and times, the VAF); the reference's outcome when that solve failed."""
    from physinv.solver.synergies import nmf

    t0 = time.perf_counter()
    ref = solve_block(PreparedBlock(blk.block, blk.settings.replace(synergies=None)))
    if not ref.result.success:
        return ref
    fin = ref.solutions[ref.result.solution]
    K, J = blk.problem.n_samples, blk.problem.n_muscles
    n = min(int(blk.settings.synergies), J)
    fit = nmf(fin.a.reshape(K, J), n, seed=blk.settings.seed)
    info = {**fit.to_dict(blk.problem.muscle_names), "requested": int(blk.settings.synergies),
            "reference": f"the block solved without synergies ({ref.result.solution.value})",
            "reference_s": time.perf_counter() - t0,
            "reference_phases_s": {k.value: v.wall_s for k, v in ref.result.phases.items()}}
    return PreparedBlock(blk.block, blk.settings, synergy_weights=fit.W), info


def solve_block(blk: PreparedBlock) -> BlockOutcome:
    """Run the requested phases on one prepared block; never raises for solver trouble (bad input
    raises `PhysinvInputError`, naming the block's muscles). With ``Settings.synergies`` and no
    weights yet, the block is first solved without them (``with_synergies``)."""
    with blk.problem.naming():
        return _solve_block(blk)


def _solve_block(blk: PreparedBlock) -> BlockOutcome:
    synergy_info = None
    if blk.settings.synergies and blk.synergy_weights is None:
        got = with_synergies(blk)
        if isinstance(got, BlockOutcome):
            return got
        blk, synergy_info = got
    settings = blk.settings
    tr, lin = blk.transcription, blk.contraction
    sols: dict[Phase, Solution] = {}
    ident: list[dict[str, Any]] = []
    infeasible: dict[str, list[float]] = {}
    ph2_problem = None
    if Phase.PHASE1 in settings.phases:
        hot, ident, infeasible = _phase1(blk, sols)
        if Phase.PHASE2 in settings.phases:
            ph2_problem = _phase2(blk, hot, sols)
    if Phase.CLASSICAL in settings.phases:
        sols[Phase.CLASSICAL] = solve_classical(tr, time_limit_s=settings.time_limit_s)
    if Phase.MSO in settings.phases:
        sols[Phase.MSO] = solve_mso(tr, blk.activation, scheme=settings.scheme)
    reports = {k: s.report for k, s in sols.items()}
    if blk.synergy_weights is not None:
        for s in sols.values():
            s.report.details["synergies"] = synergy_info or {"synergies": int(blk.synergy_weights.shape[1]),
                                                             "weights": "given"}
    for s in sols.values():
        if s.report.success:
            _with_terms(tr, s)
    key = final_phase(sols, reports)
    fin = sols[key]
    cert = _certificate(blk, fin, key) if settings.certify != "none" else None
    if cert is not None and not isinstance(cert, dict) and cert.a is not None:
        fin = sols[key] = _better_point(blk, fin, cert)
        reports[key] = fin.report
    result = _block_result(blk, fin, key, reports, ph2_problem, ident, infeasible, lin)
    if cert is not None:
        result.certificate = cert if isinstance(cert, dict) else cert.to_dict()
    return BlockOutcome(result, sols, blk.tendon_columns)


def _with_terms(tr: Transcription, s: Solution) -> None:
    s.terms = evaluate(tr, s)
    s.report.details["terms"] = s.terms
    if s.s.size:
        s.report.details["emg_scales"] = scales_of(tr.weights.emg, s.s)


def _better_point(blk: PreparedBlock, fin: Solution, cert: Any) -> Solution:
    """Phase II from the better exact point (``cert.a``, ``cert.c``) that ``--certify global`` found: the
    solution written, its report keeping the hot start's objective; the hot start's solution stays
    when that solve does not end lower. ``cert.written`` says which."""
    from physinv.certify.branch_and_bound import phase2_from

    sol = phase2_from(blk)(cert.a, cert.c)
    if not (sol.report.success and sol.report.objective < fin.report.objective):
        cert.written = "hot start (the better point did not re-converge lower)"
        return fin
    _with_terms(blk.transcription, sol)
    sol.report.details["hot_start_objective"] = fin.report.objective
    cert.write_better_point(sol.report.objective)
    return sol


def _certificate(blk: PreparedBlock, fin: Solution, key: Phase) -> Any:
    """The ``physinv.certify.Certificate`` of the block's Phase II solution (``Settings.certify``); a
    block without a converged Phase II solution, or whose certificate fails, gets a dict with the
    status and why."""
    from physinv.certify import certify
    from physinv.status import Certification

    s = blk.settings
    if key is not Phase.PHASE2 or not fin.report.success:
        why = "Phase II did not run" if key is not Phase.PHASE2 else f"Phase II ended {fin.report.status.value}"
        return {"block": blk.label, "mode": s.certify, "status": Certification.NOT_RUN.value,
                "message": f"block {blk.label!r}: no certificate: {why} (the certificate bounds a converged "
                           "Phase II solution)"}
    try:
        cert = certify(blk, phase2=(fin.report.objective, fin.a, fin.c), mode=s.certify, tol=s.certify_gap,
                       time_limit_s=s.certify_time_limit_s)
    except Exception as exc:  # the solve stands; a certificate that could not be computed says why
        return {"block": blk.label, "mode": s.certify, "status": Certification.ERROR.value,
                "message": f"block {blk.label!r}: the certificate failed: {type(exc).__name__}: {exc}"}
    return cert


def _block_result(blk: PreparedBlock, fin: Solution, key: Phase, reports: dict[Phase, PhaseReport], ph2_problem: Any,
                  ident: list[dict[str, Any]], infeasible: dict[str, list[float]], lin: Any) -> BlockResult:
    """The BlockResult of the final solution ``fin`` (phase ``key``): residuals and bounds checked
    numerically with the same equations the solvers used."""
    settings, tr = blk.settings, blk.transcription
    K, J, A = tr.K, tr.J, tr.A
    ok = fin.report.success
    nan = float("nan")
    terms = fin.terms if ok else {}
    eq = _equilibrium_residual(tr, fin.force, fin.c) if ok else np.array([nan])
    if not ok:
        dyn = np.array([nan])
    elif key is Phase.MSO:  # its own discretized dynamics, checked like Phase II's
        a_, u_ = fin.a.reshape(K, J), fin.u.reshape(K, J)
        dyn = np.asarray(discretization.residual(blk.activation, settings.scheme, a_[:-1], a_[1:], u_[:-1], u_[1:],
                                                 blk.problem.sample_period))
    elif ph2_problem is not None and key is Phase.PHASE2:
        dyn = np.concatenate([ph2_problem.dynamics_residual(fin.a, fin.u, fin.x).ravel(),
                              ph2_problem.contraction_residual(fin.x).ravel()])
    else:  # Phase I or the classical inverse: their own (linear) dynamics hold by construction
        dyn = np.array([0.0])
    viol = _bound_violation(tr, fin) if ok else nan
    res_mask = np.asarray(tr.problem.actuators.is_reserve, bool)
    max_reserve = 0.0
    if ok and A and res_mask.any():
        cf = fin.c.reshape(K, A) * tr.problem.actuators.optimal_force[None, :]
        max_reserve = float(np.max(np.abs(cf[:, res_mask])))
    at_upper = []
    if ok:
        aa = fin.a.reshape(K, J)
        at_upper = [tr.problem.muscle_names[j] for j in np.flatnonzero((aa > 1 - BOUND_TOL).any(axis=0))]
    return BlockResult(
        label=blk.label, muscles=list(tr.problem.muscle_names), dofs=list(tr.problem.dof_names),
        actuators=list(tr.problem.actuators.names), samples=K, phases=reports,
        objective=float(sum(terms.values())) if ok else nan, objective_terms={k: float(v) for k, v in terms.items()},
        identified_model={"runs": ident, "order_used": settings.identification_order} if ident else None,
        max_reserve=max_reserve, max_equilibrium_residual=float(np.max(np.abs(eq))) if ok else nan,
        max_dynamics_residual=float(np.max(np.abs(dyn))) if ok else nan, max_bound_violation=viol,
        muscles_at_upper_bound=at_upper, contraction_r2_min=float(lin.model.r2.min()), infeasible=infeasible,
        emg_scales=scales_of(tr.weights.emg, fin.s) if ok else {},
        solution=key,
    )


def _solve_block_quietly(blk: PreparedBlock) -> BlockOutcome:
    """`solve_block` without cvxpy's "Solution may be inaccurate" warning (a Phase I stopped early,
    e.g. at its time limit): the block's status says so (acceptable, time_limit), in the table."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
        return solve_block(blk)


def _equilibrium_residual(tr: Transcription, F: np.ndarray, c: np.ndarray) -> np.ndarray:
    """[K, N] Σ R F + B c − τ (N·m or N) from forces in N."""
    p = tr.problem
    r = moment_sum(p.moment_arms, np.reshape(F, (tr.K, tr.J))) - p.joint_moments
    if tr.A:
        r = r + np.reshape(c, (tr.K, tr.A)) @ p.actuation_matrix().T
    return r


def _bound_violation(tr: Transcription, sol: Solution) -> float:
    b = tr.bounds()
    viol = 0.0
    for name in ("a", "u", "c"):
        lo, hi = b[name]
        x = sol[name]
        if x.size:
            viol = max(viol, float(np.max(np.maximum(lo - x, 0))), float(np.max(np.maximum(x - hi, 0))))
    return viol


def _versions() -> dict[str, str]:
    """Versions of the solver packages (read from their metadata: nothing is imported for it)."""
    from importlib.metadata import version

    import scipy

    import physinv

    return {"physinv": physinv.__version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "cvxpy": version("cvxpy"), "clarabel": version("clarabel"),
            "casadi": version("casadi"), "platform": platform.platform()}


def solve(problem: Problem, settings: Settings | None = None, *,
          progress: Callable[[str], None] | None = None) -> Result:
    """Solve ``problem``: excitations, activations and forces of every muscle (see module docstring)."""
    t_start = time.perf_counter()
    prepared = prepare(problem, settings)
    settings = prepared.settings
    blocks = prepared.blocks
    if progress and prepared.tendons is not None and (prepared.tendons.compliant or settings.tendon_compliance):
        progress(prepared.tendons.describe(prepared.problem.n_muscles))
    t_dec = time.perf_counter() - t_start
    big = sum(b.problem.n_muscles * b.problem.n_samples >= PARALLEL_MIN_MUSCLE_SAMPLES for b in blocks)
    if settings.parallel is True:
        cpus = cores_available()
    else:  # sampling the free cores takes 50 ms: only where the answer matters
        cpus = free_cores() if settings.parallel == "auto" and big >= 2 and len(blocks) > 1 else 1
    parallel = settings.parallel is True or cpus > 1
    t_solve = time.perf_counter()
    outcomes: list[BlockOutcome] = []
    if parallel and len(blocks) > 1:
        with BlockPool(min(len(blocks), cpus)) as pool:
            for o in pool.map(_solve_block_quietly, blocks):
                outcomes.append(o)
                if progress:
                    progress(f"block {o.result.label}: {o.result.status}")
    else:
        for blk in blocks:
            o = _solve_block_quietly(blk)
            outcomes.append(o)
            if progress:
                progress(f"block {o.result.label}: {o.result.status}")
    t_solve = time.perf_counter() - t_solve
    result = merge(prepared.problem, [b.block for b in blocks], outcomes, prepared.actuator_only, settings)
    if prepared.tendons is not None and (result.tendons or prepared.tendons.compliant):
        result.tendons = {**prepared.tendons.to_dict(), **result.tendons}
    if emg_active(settings.objective):
        reference = None
        if settings.objective.emg.reference:
            if progress:
                progress("effort-only reference solve (EMG not used) for the tracking report")
            reference = solve(prepared.problem, settings.replace(objective=effort_objective(settings.objective)))
        result.emg_tracking = tracking_summary(prepared.problem, settings, result, reference)
    result.metabolics, result.metabolic_power = result_metabolics(prepared.problem, result, settings)
    result.timings = {"decompose_s": t_dec, "blocks_s": t_solve, "total_s": time.perf_counter() - t_start,
                      "parallel": float(parallel and len(blocks) > 1)}
    result.versions = _versions()
    return result


def tendon_outputs(problem: Problem, result: Result, ft_all: np.ndarray, dft_all: np.ndarray,
                   curves: str = "degroote_fregly") -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(``Result.tendons``, ``Result.tendon_states``) of the compliant muscles of ``problem``: the final
    solution's tendon states ``ft_all``, ``dft_all`` [K, J] where it has them (exact contraction; NaN
    elsewhere), else F~T = F/Fmax of its forces with backward-Euler rates (affine contraction, the
    classical inverse); fiber length and velocity and tendon strain from them
    (``physinv.physiology.contraction.compliant_state``, on the tendon curve of the family ``curves``).
    Nothing without compliant muscles."""
    from physinv.physiology.contraction import compliant_state, tendon_rates

    cols = np.flatnonzero(~np.asarray(problem.muscles.ignore_tendon_compliance, bool))
    if not cols.size:
        return {}, {}
    info: dict[str, Any] = {"compliant_muscles": [problem.muscle_names[j] for j in cols]}
    fmax = np.asarray(problem.muscles.max_isometric_force)[cols]
    ft, dft = ft_all[:, cols], dft_all[:, cols]
    states = np.isfinite(ft).all(axis=0)
    from_force = result.force[:, cols] / fmax
    ft = np.where(states, ft, from_force)
    dft = np.where(states, dft, tendon_rates(from_force, problem.sample_period))
    out: dict[str, np.ndarray] = {}
    if np.all(np.isfinite(ft)):
        st = compliant_state(problem.muscles.subset(cols), ft, dft, problem.lmt[:, cols], problem.vmt[:, cols], curves)
        out = {"normalized_tendon_force": st.normalized_tendon_force, "normalized_fiber_length": st.normalized_fiber_length,
               "normalized_fiber_velocity": st.normalized_fiber_velocity, "tendon_strain": st.tendon_strain,
               "normalized_tendon_force_rate": dft}
        rng = lambda x: [round(float(np.min(x)), 4), round(float(np.max(x)), 4)]  # noqa: E731
        info["ranges"] = {problem.muscle_names[j]: {
            "normalized_fiber_length": rng(st.normalized_fiber_length[:, i]),
            "normalized_fiber_velocity": rng(st.normalized_fiber_velocity[:, i]),
            "tendon_strain": rng(st.tendon_strain[:, i]), "states": "solved" if states[i] else "from forces"}
            for i, j in enumerate(cols)}
    return info, out


def merge(problem: Problem, blocks: list[Block], outcomes: list[BlockOutcome], only: Any,
          settings: Settings) -> Result:
    """Stitch the blocks' solutions and the closed-form dofs back into whole-problem arrays."""
    K, J, A = problem.n_samples, problem.n_muscles, len(problem.actuators)
    nan = lambda *s: np.full(s, np.nan)  # noqa: E731
    kept = ("final", Phase.PHASE1, Phase.CLASSICAL, Phase.MSO)  # the solutions a Result carries
    arrays = {ph: {"a": nan(K, J), "u": nan(K, J), "c": nan(K, A), "F": nan(K, J)} for ph in kept}
    tendon = {"ft": nan(K, J), "dft": nan(K, J)}  # the final solution's tendon states, where it has them
    for blk, out in zip(blocks, outcomes):
        sols = out.solutions
        fin = sols.get(final_phase(sols, out.result.phases)) if sols else None
        if fin is not None and fin["ft"].size:
            cols = blk.muscle_index[out.tendon_columns]
            for name in ("ft", "dft"):
                tendon[name][:, cols] = fin[name].reshape(K, -1)
        for ph in kept:
            key = final_phase(sols, out.result.phases) if ph == "final" else ph
            if key not in sols:
                continue
            s = sols[key]
            Jb, Ab = blk.muscle_index.size, blk.actuator_index.size
            for name, values in (("a", s.a), ("u", s.u), ("F", s.force)):
                arrays[ph][name][:, blk.muscle_index] = values.reshape(K, Jb)
            if Ab:
                arrays[ph]["c"][:, blk.actuator_index] = s.c.reshape(K, Ab)
    for ph in arrays:
        if only.actuator_index.size:
            arrays[ph]["c"][:, only.actuator_index] = only.controls
    # Closed-form dofs' cost, with the same actuator weights as the blocks.
    w = objective_data(settings.objective, problem)
    only_obj = 0.0
    if "actuator" in w.terms and only.actuator_index.size:
        W = w.terms["actuator"].reshape(K, A)[:, only.actuator_index]
        only_obj = float(np.sum(W * only.controls**2))
    F = arrays["final"]["F"]
    c = arrays["final"]["c"]
    R = problem.moment_arms
    muscle_moments = moment_sum(R, np.nan_to_num(F))
    B = problem.actuation_matrix()
    act_force = c * problem.actuators.optimal_force[None, :]
    resid = muscle_moments + (np.nan_to_num(c) @ B.T if A else 0.0) - problem.joint_moments
    terms: dict[str, float] = {}
    for o in outcomes:
        for k, v in o.result.objective_terms.items():
            terms[k] = terms.get(k, 0.0) + v
    if only_obj:
        terms["actuator"] = terms.get("actuator", 0.0) + only_obj
    objective = float(sum(terms.values())) if all(o.result.success for o in outcomes) else float("nan")
    # which arrays of each kept phase a Result carries (as Result.phase1, .classical, .mso)
    carried = {Phase.PHASE1: (("excitation", "u"), ("activation", "a"), ("force", "F")),
               Phase.CLASSICAL: (("activation", "a"), ("force", "F"), ("actuator_control", "c")),
               Phase.MSO: (("excitation", "u"), ("activation", "a"), ("force", "F"), ("actuator_control", "c"))}
    extra = {ph: {name: arrays[ph][q] for name, q in fields} if any(ph in o.solutions for o in outcomes) else {}
             for ph, fields in carried.items()}
    phase1, classical, mso = extra[Phase.PHASE1], extra[Phase.CLASSICAL], extra[Phase.MSO]
    result = Result(
        name=problem.name, time=np.asarray(problem.time), muscle_names=list(problem.muscle_names),
        dof_names=list(problem.dof_names), dof_types=list(problem.dof_types),
        actuator_names=list(problem.actuators.names),
        actuator_dofs=list(problem.actuators.dof),
        excitation=arrays["final"]["u"], activation=arrays["final"]["a"], force=F, actuator_control=c,
        actuator_force=act_force, equilibrium_residual=resid, joint_moments=np.asarray(problem.joint_moments),
        muscle_moments=muscle_moments, blocks=[o.result for o in outcomes], settings=settings.to_dict(),
        objective=objective, objective_terms=terms, phase1=phase1, classical=classical, mso=mso,
        actuator_only={"dofs": [problem.dof_names[n] for n in only.dof_index], "infeasible": only.infeasible,
                       "objective": only_obj},
        identification=[r for o in outcomes if o.result.identified_model for r in o.result.identified_model["runs"]],
        emg=None if problem.emg is None else {"channels": list(problem.emg.channels), "data": np.asarray(problem.emg.data),
                                              "muscle_map": {k: list(v) for k, v in problem.emg.muscle_map.items()}},
        extras={k: np.asarray(v) for k, v in problem.extras.items()},
        provenance=dict(problem.provenance),
        mean_moment_arms=np.asarray(R, float).mean(axis=0).T,
    )
    result.tendons, result.tendon_states = tendon_outputs(problem, result, tendon["ft"], tendon["dft"], settings.curves)
    return result
