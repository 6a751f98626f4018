"""Per-phase iterations and CPU of some benchmarks/metabolic.py methods on one trial (no OpenSim).

    python benchmarks/eid_profile.py [--trial 3dwalking] [--methods EID,EID_matched]

Each method solved once after a warm-up classical solve (imports), printing the total wall and CPU
seconds and, per block and phase, the status, iterations, wall and CPU seconds and objective. For
side-by-side comparisons of two checkouts run it from each with ``PYTHONPATH`` set to that checkout.
"""
from __future__ import annotations

import argparse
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
    args = ap.parse_args()
    from physinv.problem import Problem
    from physinv.solver.pipeline import solve

    problem = Problem.load(Path(args.shared) / TRIALS[args.trial]["bundle"])
    ms = methods()
    solve(problem, ms["physinv_classical"])  # warm-up
    for name in args.methods.split(","):
        t0, c0 = time.perf_counter(), time.process_time()
        r = solve(problem, ms[name])
        print(f"{name}: {r.status} wall {time.perf_counter() - t0:.2f} s cpu {time.process_time() - c0:.2f} s")
        for b in r.blocks:
            for ph, rep in b.phases.items():
                print(f"  {b.label} {ph}: {rep.status} {rep.iterations} it, wall {rep.wall_s:.2f} s, "
                      f"cpu {rep.cpu_s:.2f} s, objective {rep.objective:.4f}")


if __name__ == "__main__":
    main()
