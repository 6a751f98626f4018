"""Per-phase iterations and CPU of some benchmarks/metabolic.py methods on one trial (no OpenSim).

    python benchmarks/eid_profile.py [--trial 3dwalking] [--methods EID,EID_matched] [--parallel auto|true|false]

Each method solved once after a warm-up classical solve (imports), printing the total wall and CPU
seconds (this process and, when the blocks ran in parallel processes, theirs), whether the blocks
ran in parallel, the 1-minute load average before and after, and, per block and phase, the status,
iterations, wall and CPU seconds and objective (Phase I: the majorize–minimize rounds and their
Clarabel iterations; Phase II: the build seconds, program plus CasADi/IPOPT function creation).
For side-by-side comparisons of two checkouts run it from each with ``PYTHONPATH`` set to that
checkout. ``--parallel true`` forces the blocks into parallel processes even on a busy machine.
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from benchmarks.common import DEFAULT_SHARED  # noqa: E402
from benchmarks.metabolic import TRIALS, methods  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trial", default="3dwalking", choices=sorted(TRIALS))
    ap.add_argument("--methods", default="EID")
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--parallel", default="auto", choices=("auto", "true", "false"),
                    help="blocks in parallel processes (default auto: when two cores are free)")
    args = ap.parse_args()
    from physinv.problem import Problem
    from physinv.solver.pipeline import solve

    problem = Problem.load(Path(args.shared) / TRIALS[args.trial]["bundle"])
    ms = methods()
    par = {"auto": "auto", "true": True, "false": False}[args.parallel]
    solve(problem, ms["physinv_classical"])  # warm-up
    for name in args.methods.split(","):
        load0 = os.getloadavg()[0]
        t0, c0 = time.perf_counter(), time.process_time()
        ch0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        r = solve(problem, ms[name].replace(parallel=par))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        ch1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        child = (ch1.ru_utime + ch1.ru_stime) - (ch0.ru_utime + ch0.ru_stime)
        print(f"{name}: {r.status} wall {wall:.2f} s cpu {cpu:.2f} s (+ {child:.2f} s in block processes), "
              f"parallel {bool(r.timings.get('parallel'))}, load {load0:.2f} -> {os.getloadavg()[0]:.2f}, "
              f"objective {r.objective:.10g}")
        for b in r.blocks:
            for ph, rep in b.phases.items():
                extra = ""
                if ph == "phase1" and "metabolic_majorize_minimize" in rep.details:
                    mm = rep.details["metabolic_majorize_minimize"]
                    extra = f", MM rounds {mm['rounds']} (iterations {mm['iterations']})"
                elif ph == "phase2":
                    extra = f", build {rep.build_s:.2f} s"
                print(f"  {b.label} {ph}: {rep.status} {rep.iterations} it, wall {rep.wall_s:.2f} s, "
                      f"cpu {rep.cpu_s:.2f} s, objective {rep.objective:.10g}{extra}")


if __name__ == "__main__":
    main()
