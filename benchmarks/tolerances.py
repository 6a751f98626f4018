"""Solver tolerances chosen by measurement: objective and residuals against the precise solve.

    python benchmarks/tolerances.py [--shared ../shared] [--problems a.npz,b.npz] [--out benchmarks/results/tolerances.json]

For every problem (the embedded default trial with the stress cost; the shared 3-D walking bundle
on MocoInverse's grid with the MocoInverse cost; the shared gait10dof bundle; any imported
problem files given with --problems) and every candidate (IPOPT tol, Clarabel tol), a whole
``solve`` (serial, both phases) is compared with ``precise=True`` (IPOPT tol 1e-8, Clarabel 1e-8):
relative objective difference, max equilibrium / dynamics residuals and bound violation, Phase I
and Phase II CPU seconds and iterations. The candidates are set through the module tables
(``IPOPT_TOLERANCES``, ``CLARABEL_TOLERANCES``), i.e. exactly what the default settings use; since
Phase I stops at ``CLARABEL_HOT_START_GAP`` when Phase II follows (every solve here), the Clarabel
candidate sets its feasibility tolerance (benchmarks/phase1_hot_start.py --models varies both).
No timing is asserted; the machine is shared.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from benchmarks.common import DEFAULT_SHARED, git_state, machine_info, python_versions, write_json  # noqa: E402

from physinv.datasets import default_trial_path  # noqa: E402
from physinv.objective import Objective  # noqa: E402
from physinv.problem import Problem  # noqa: E402
from physinv.settings import Settings  # noqa: E402
from physinv.solver import phase1, phase2  # noqa: E402
from physinv.solver.pipeline import solve  # noqa: E402

CANDIDATES = [(1e-8, 1e-4), (1e-6, 1e-6), (1e-7, 1e-6), (1e-7, 1e-4), (3e-7, 1e-6)]
"""(IPOPT tol, Clarabel tol) pairs tried by default; the first is the chosen default."""


def run(problem: Problem, settings: Settings) -> dict:
    w, c = time.perf_counter(), time.process_time()
    r = solve(problem, settings.replace(parallel=False, phases=("phase1", "phase2")))
    w, c = time.perf_counter() - w, time.process_time() - c
    ph = lambda name, key: sum(b.phases[name].__dict__[key] for b in r.blocks if name in b.phases)  # noqa: E731
    return {"status": r.status, "objective": r.objective, "wall_s": w, "cpu_s": c,
            "phase1_cpu_s": ph("phase1", "cpu_s"), "phase2_cpu_s": ph("phase2", "cpu_s"),
            "phase1_iterations": ph("phase1", "iterations"), "phase2_iterations": ph("phase2", "iterations"),
            "max_equilibrium_residual": max(b.max_equilibrium_residual for b in r.blocks),
            "max_dynamics_residual": max(b.max_dynamics_residual for b in r.blocks),
            "max_bound_violation": max(b.max_bound_violation for b in r.blocks)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--problems", default="", help="comma-separated extra problem files (.npz from physinv import)")
    ap.add_argument("--candidates", default=None, help="IPOPT:CLARABEL tolerance pairs, comma-separated")
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "tolerances.json"))
    args = ap.parse_args()
    candidates = CANDIDATES if not args.candidates else \
        [tuple(float(x) for x in c.split(":")) for c in args.candidates.split(",")]
    export = Path(args.shared) / "reference" / "export"
    cases = [("walking3d default trial, stress2", Problem.load(default_trial_path()), Settings())]
    for name, rel, obj in (("3dwalking mocogrid, mocoinverse cost", "3dwalking_mocogrid", Objective.mocoinverse()),
                           ("gait10dof, stress2", "gait10dof_dt0.01", Objective())):
        f = export / rel / "bundle.npz"
        if f.is_file():
            cases.append((name, Problem.load(f, name=rel), Settings(objective=obj)))
    for f in filter(None, args.problems.split(",")):
        cases.append((f"{Path(f).stem}, stress2", Problem.load(f), Settings()))
    default_ipopt, default_clarabel = dict(phase2.IPOPT_TOLERANCES["default"]), dict(phase1.CLARABEL_TOLERANCES)
    rows = []
    try:
        for name, prob, settings in cases:
            ref = run(prob, settings.replace(precise=True))
            row = {"problem": name, "precise": ref, "candidates": []}
            for ip, cl in candidates:
                phase2.IPOPT_TOLERANCES["default"]["tol"] = ip
                phase1.CLARABEL_TOLERANCES["default"] = cl
                r = run(prob, settings)
                r.update(ipopt_tol=ip, clarabel_tol=cl,
                         rel_objective_diff=abs(r["objective"] - ref["objective"]) / abs(ref["objective"]),
                         cpu_ratio_vs_precise=r["cpu_s"] / ref["cpu_s"])
                row["candidates"].append(r)
                print(f"{name:<40} ipopt {ip:.0e} clarabel {cl:.0e}: rel diff {r['rel_objective_diff']:.1e}, "
                      f"PhI it {r['phase1_iterations']} (precise {ref['phase1_iterations']}), PhII it "
                      f"{r['phase2_iterations']} ({ref['phase2_iterations']}), cpu {r['cpu_s']:.2f} s vs {ref['cpu_s']:.2f} s, "
                      f"eq resid {r['max_equilibrium_residual']:.1e} dyn {r['max_dynamics_residual']:.1e}", flush=True)
            rows.append(row)
    finally:
        phase2.IPOPT_TOLERANCES["default"].update(default_ipopt)
        phase1.CLARABEL_TOLERANCES.update(default_clarabel)
    out = {"command": "python benchmarks/tolerances.py" + (f" --problems {args.problems}" if args.problems else "")
           + (f" --candidates {args.candidates}" if args.candidates else ""),
           "defaults": {"ipopt": default_ipopt, "clarabel": default_clarabel["default"]},
           "candidates": candidates, "problems": rows,
           "max_rel_objective_diff_by_candidate": {
               f"ipopt {ip:g} clarabel {cl:g}": max(r["candidates"][i]["rel_objective_diff"] for r in rows)
               for i, (ip, cl) in enumerate(candidates)},
           "machine": machine_info(), "versions": python_versions(), "git": git_state()}
    print(f"wrote {write_json(args.out, out)}")


if __name__ == "__main__":
    main()
