"""Phase I with the default and with the hot-start tolerances, and Phase II from each, side by side.

    python benchmarks/phase1_hot_start.py [--repeat 7] [--shared ../shared] [--out benchmarks/results/phase1_hot_start.json]

Per leg of the 3-D walking trial at 114 samples (../shared/reference/export/3dwalking_dt0.01, the
embedded default trial; default settings), in this one process, the two variants interleaved in
every repeat: Phase I CPU seconds (transcription + build + compile + solve, as
``benchmarks/solver_walking.py`` counts ``phase1_cpu_s``) with ``hot_start`` False (Clarabel's gap
and feasibility tolerances 1e-4) and True (gap ``CLARABEL_HOT_START_GAP``), Clarabel's iterations
and Phase I objective, then Phase II (default settings) from that point: its iterations, CPU seconds
and objective. Medians and ranges over ``--repeat``; the relative Phase II objective difference of
the hot-start variant. Asserts nothing about time.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from benchmarks.common import machine_info  # noqa: E402
from physinv.io.results import write_json  # noqa: E402
from physinv.problem import Problem  # noqa: E402
from physinv.settings import Settings  # noqa: E402
from physinv.solver.phase1 import CLARABEL_HOT_START_GAP  # noqa: E402
from physinv.solver.phase2 import Phase2  # noqa: E402
from physinv.solver.prepare import PreparedBlock, prepare  # noqa: E402
from physinv.solver.windows import phase1_program  # noqa: E402

VARIANTS = {"default_tolerances": False, "hot_start_tolerances": True}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=str(HERE.parent.parent / "shared"))
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", default=str(HERE / "results" / "phase1_hot_start.json"))
    args = ap.parse_args()
    machine = machine_info()
    bundle = Path(args.shared) / "reference" / "export" / "3dwalking_dt0.01" / "bundle.npz"
    if not bundle.exists():
        sys.exit(f"shared data not found at {args.shared} (use --shared)")
    s = Settings()
    blocks = prepare(Problem.load(bundle, name="3dwalking_dt0.01"), s).blocks
    models = [b.identified()[0] for b in blocks]
    raw: dict[tuple[str, str], list[tuple[float, ...]]] = {}
    for rep in range(args.repeat + 1):  # the first round warms up
        for b, lin in zip(blocks, models):
            for name, hot in VARIANTS.items():
                c0 = time.process_time()
                fresh = PreparedBlock(b.block, s)
                tr = fresh.transcription
                ph1 = phase1_program(tr, lin, initial=s.initial, hot_start=hot).solve()
                c1 = time.process_time()
                ph2 = Phase2(tr, fresh.activation, scheme=s.scheme, initial=s.initial).solve(ph1.a, ph1.u, ph1.c)
                c2 = time.process_time()
                if rep:
                    raw.setdefault((b.label, name), []).append(
                        (c1 - c0, c2 - c1, ph1.report.iterations, ph2.report.iterations, ph2.report.objective,
                         ph1.report.objective, float(ph2.report.success)))
    rows = []
    for b in blocks:
        row: dict = {"block": b.label}
        for name in VARIANTS:
            r = np.array(raw[(b.label, name)])
            row[name] = {"phase1_cpu_s": float(np.median(r[:, 0])), "phase1_cpu_s_range": [r[:, 0].min(), r[:, 0].max()],
                         "clarabel_iterations": sorted({int(x) for x in r[:, 2]}),
                         "phase1_objective": float(r[-1, 5]),
                         "phase2_cpu_s": float(np.median(r[:, 1])),
                         "phase2_iterations": sorted({int(x) for x in r[:, 3]}),
                         "phase2_objective": float(r[-1, 4]), "phase2_all_success": bool(r[:, 6].all())}
        ref, new = row["default_tolerances"]["phase2_objective"], row["hot_start_tolerances"]["phase2_objective"]
        row["phase2_rel_objective_diff"] = abs(new - ref) / abs(ref)
        rows.append(row)
        d, h = row["default_tolerances"], row["hot_start_tolerances"]
        print(f"{b.label:<6} Phase I CPU {d['phase1_cpu_s']:.4f} -> {h['phase1_cpu_s']:.4f} s, Clarabel it "
              f"{d['clarabel_iterations']} -> {h['clarabel_iterations']}; Phase II it {d['phase2_iterations']} -> "
              f"{h['phase2_iterations']}, objective {ref:.12g} -> {new:.12g} (rel {row['phase2_rel_objective_diff']:.1e})")
    out = {"command": f"python benchmarks/phase1_hot_start.py --repeat {args.repeat}", "machine": machine,
           "hot_start_gap": CLARABEL_HOT_START_GAP, "repeat": args.repeat, "blocks": rows,
           "loadavg_at_end": list(os.getloadavg())}
    print(f"wrote {write_json(Path(args.out), out)}")


if __name__ == "__main__":
    main()
