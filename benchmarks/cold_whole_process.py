"""Two checkouts' whole cold physinv process side by side (issue 11: the physinv side of end_to_end).

    python benchmarks/cold_whole_process.py --old /path/to/main --new . --grid grid.npy [--repeats 5]

Runs ``benchmarks/physinv_runner.py --source import --trial 3dwalking --no-classical`` of each
checkout (its own code on ``PYTHONPATH``) on moco3dwalking with the time grid ``--grid`` (MocoInverse's
solution grid: import_speed.py's end_to_end writes it to WORK/end_to_end/grid.npy), old and new
interleaved (the order alternates), every run with its own fresh, empty ``PHYSINV_CACHE``; wall and
CPU (user + system of the process and every child it waited for, ``os.wait4``). Prints each run and
the medians; writes ``--out``/cold_whole_process.json. Checks that both give the same objective.
Compile each checkout's bytecode first (``python -m compileall -q physinv benchmarks identification``)
so that neither pays for compiling its sources.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.common import DEFAULT_SHARED, PYTHON, machine_info, run_child, write_json  # noqa: E402


def one_run(repo: Path, grid: Path, shared: Path, d: Path) -> dict:
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    env = dict(os.environ, PHYSINV_CACHE=str(d / "cache"), PYTHONPATH=str(repo))
    cmd = [PYTHON, repo / "benchmarks" / "physinv_runner.py", "--source", "import", "--trial", "3dwalking",
           "--shared", shared, "--grid", grid, "--no-classical", "--out", d / "out"]
    load = os.getloadavg()[0]
    r = run_child(cmd, log=d / "run.log", env=env)
    if r.returncode != 0:
        raise SystemExit(f"{repo}: physinv_runner failed (exit {r.returncode}); see {r.log}")
    st = json.loads((d / "out" / "stats.json").read_text())
    return dict(wall_s=r.wall_s, cpu_s=r.cpu_s, peak_rss_mb=r.peak_rss_mb, load_at_start=load,
                objective=st["objective"], import_s=st["import_s"], worker_s=st["import_timings_s"].get("worker"),
                pipeline_wall_s=st["pipeline_wall_s"], model_cache=st["model_cache"]["status"],
                parent_cpu_s=st["cpu_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True, help="checkout to compare against (e.g. main)")
    ap.add_argument("--new", default=str(Path(__file__).resolve().parents[1]))
    ap.add_argument("--grid", required=True, help=".npy time grid (MocoInverse's, as import_speed.py's end_to_end)")
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=None, help="work folder (default: a temporary one, kept)")
    args = ap.parse_args()
    repos = {"old": Path(args.old).resolve(), "new": Path(args.new).resolve()}
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="cold_whole_process_"))
    runs: dict[str, list] = {k: [] for k in repos}
    for i in range(args.repeats):
        order = list(repos) if i % 2 == 0 else list(reversed(list(repos)))
        for k in order:
            r = one_run(repos[k], Path(args.grid).resolve(), Path(args.shared).resolve(), out / f"{k}{i}")
            runs[k].append(r)
            print(f"{k} {i}: wall {r['wall_s']:.2f} s, cpu {r['cpu_s']:.2f} s, import {r['import_s']:.2f} s, "
                  f"load {r['load_at_start']:.1f}, objective {r['objective']!r}", flush=True)
    summary = {k: dict(repo=str(repos[k]), median_wall_s=statistics.median(r["wall_s"] for r in v),
                       median_cpu_s=statistics.median(r["cpu_s"] for r in v),
                       median_import_s=statistics.median(r["import_s"] for r in v),
                       objectives=sorted({r["objective"] for r in v})) for k, v in runs.items()}
    same = summary["old"]["objectives"] == summary["new"]["objectives"]
    res = dict(command=" ".join(sys.argv), machine=machine_info(), summary=summary, same_objective=same, runs=runs,
               wall_ratio_new_over_old=summary["new"]["median_wall_s"] / summary["old"]["median_wall_s"],
               cpu_ratio_new_over_old=summary["new"]["median_cpu_s"] / summary["old"]["median_cpu_s"])
    path = write_json(out / "cold_whole_process.json", res)
    for k, s in summary.items():
        print(f"{k}: median wall {s['median_wall_s']:.2f} s, cpu {s['median_cpu_s']:.2f} s ({s['repo']})")
    print(f"new/old: wall {res['wall_ratio_new_over_old']:.2f}, cpu {res['cpu_ratio_new_over_old']:.2f}; "
          f"same objective: {same}; wrote {path}")
    if not same:
        raise SystemExit("the two checkouts give different objectives")


if __name__ == "__main__":
    main()
