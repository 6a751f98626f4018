"""Knee contact force vs the instrumented implant on the GC5 subject: every method in one run.

    python benchmarks/knee_loads_gc5.py [--shared ../shared] [--trials ss1,ss3,ss8]

= ``physinv validate knee-loads --data ../shared/data/gc5 --out benchmarks/results --name knee_loads_gc5 --jobs 2``:
writes benchmarks/results/knee_loads_gc5.json (schema: trials / mean / recommended / reference_so_jr),
knee_loads_gc5.png (contact force vs in vivo over the gait cycle + metrics table), knee_loads_gc5_curves.csv
and knee_loads_gc5.html. Each trial: one OpenSim import, one solve per objective (Phase I + Phase II; the
classical inverse with the default objective's solve), one JointReaction run for all force sets.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", default=str(HERE.parent.parent / "shared"), help="the shared data folder")
    ap.add_argument("--trials", default=None, help="comma-separated trials (default all)")
    ap.add_argument("--methods", default=None, help="comma-separated methods (default all)")
    ap.add_argument("--jobs", type=int, default=2, help="trials at once, in separate processes (default 2: the machine has 2 cores)")
    ap.add_argument("--out", default=str(HERE / "results"))
    a = ap.parse_args(argv)
    from physinv.cli import main as physinv_main

    args = ["validate", "knee-loads", "--data", str(Path(a.shared) / "data" / "gc5"), "--out", a.out,
            "--name", "knee_loads_gc5", "--jobs", str(a.jobs)]
    args += ["--trials", a.trials] if a.trials else []
    args += ["--methods", a.methods] if a.methods else []
    return physinv_main(args)


if __name__ == "__main__":
    sys.exit(main())
