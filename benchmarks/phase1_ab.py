"""Phase I, the classical inverse and the `physinv demo` process of two checkouts, side by side.

    python benchmarks/phase1_ab.py A_CHECKOUT B_CHECKOUT [--repeat 3] [--out FILE.json]
    e.g. python benchmarks/phase1_ab.py /work/main .
    python benchmarks/phase1_ab.py . . --smoke --out /tmp/ab.json   # 114 samples only, one demo each

CPU seconds (the machine is shared: the two checkouts alternate, so both see the same load), each
in its own interpreter with that checkout first on ``sys.path``:
* per leg of the embedded default trial (114 samples, default settings, identification excluded):
  Phase I (transcription + build + compile + solve, the program ``solve`` runs when Phase II follows:
  ``hot_start=True`` in a checkout that has it) and the classical
  inverse, minimum and median of ``--repeat``;
* Phase I of the right leg resampled to 1000 Hz (1131 samples) and tiled to 10 cycles (1140), the
  best of two (windowed above ``WINDOWED_ABOVE`` samples);
* the whole ``physinv demo --quiet`` process (``--repeat`` runs each, after one warm-up that fills a
  private identification cache and a bytecode cache under the system's temporary folder).
Prints one line per checkout and measurement (and writes them as JSON with ``--out``); asserts
nothing about time.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r'''
import json, sys, time
repo, repeat, smoke = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
sys.path.insert(0, repo)
import physinv
assert physinv.__file__.startswith(repo), physinv.__file__
from benchmarks.long_trials import tile_cycles
from physinv.datasets import default_trial_path
from physinv.problem import Problem
from physinv.settings import Settings
from physinv.solver.classical import solve_classical
from physinv.solver.prepare import PreparedBlock, prepare
from physinv.solver.windows import solve_phase1

import inspect
p0, s = Problem.load(default_trial_path()), Settings()
# what solve runs when Phase II follows: the hot-start tolerances, in a checkout that has them
hot = {"hot_start": True} if "hot_start" in inspect.signature(solve_phase1).parameters else {}
out = {}
for b in prepare(p0, s).blocks:
    lin = b.identified()[0]
    t1, tc = [], []
    for _ in range(repeat):
        c0 = time.process_time()
        sol = solve_phase1(PreparedBlock(b.block, s).transcription, lin, initial=s.initial, **hot)
        c1 = time.process_time()
        cl = solve_classical(PreparedBlock(b.block, s).transcription)
        t1.append(c1 - c0)
        tc.append(time.process_time() - c1)
    out[b.label] = {"phase1_cpu_s": [min(t1), sorted(t1)[len(t1) // 2]], "phase1_iterations": sol.report.iterations,
                    "classical_cpu_s": [min(tc), sorted(tc)[len(tc) // 2]], "classical_iterations": cl.report.iterations}
for label, p in () if smoke else (("1131 samples (1000 Hz)", p0.resample(1000.0)),
                                   ("1140 samples (10 cycles)", tile_cycles(p0, 10))):
    blk = prepare(p, s).blocks[0].block
    lin = PreparedBlock(blk, s).identified()[0]
    best = []
    for _ in range(2):
        c0 = time.process_time()
        sol = solve_phase1(PreparedBlock(blk, s).transcription, lin, initial=s.initial, **hot)
        best.append(time.process_time() - c0)
    out[label] = {"phase1_cpu_s": min(best), "phase1_iterations": sol.report.iterations}
print(json.dumps(out))
'''


def demo_cpu(repo: Path, env: dict[str, str]) -> float:
    """CPU seconds (user + sys) of one `physinv demo --quiet` process of ``repo``."""
    with tempfile.TemporaryDirectory(prefix="physinv_ab_") as tmp:
        before = os.times()
        subprocess.run([sys.executable, "-m", "physinv", "demo", "--quiet", "--out", str(Path(tmp) / "o")],
                       cwd=repo, env={**env, "PYTHONPATH": str(repo)}, check=True, stdout=subprocess.DEVNULL)
        after = os.times()
    return (after.children_user - before.children_user) + (after.children_system - before.children_system)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=None, help="also write the measurements as JSON to this file")
    ap.add_argument("--smoke", action="store_true", help="114 samples only, --repeat 1")
    args = ap.parse_args()
    if args.smoke:
        args.repeat = 1
    repos = [Path(args.a).resolve(), Path(args.b).resolve()]
    work = Path(tempfile.mkdtemp(prefix="physinv_ab_cache_"))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(PHYSINV_CACHE=str(work / "identification"), PYTHONPYCACHEPREFIX=str(work / "pyc"))
    out: dict = {"command": "python benchmarks/phase1_ab.py " + " ".join(sys.argv[1:]),
                 "loadavg_at_start": list(os.getloadavg()), "checkouts": {}}
    print(f"load average {os.getloadavg()}")
    for repo in repos:
        r = subprocess.run([sys.executable, "-c", CHILD, str(repo), str(args.repeat), str(int(args.smoke))], cwd=repo,
                           env=env, capture_output=True, text=True, check=True)
        print(f"{repo}: {r.stdout.strip().splitlines()[-1]}")
        out["checkouts"][str(repo)] = json.loads(r.stdout.strip().splitlines()[-1])
    for repo in repos:
        demo_cpu(repo, env)  # warm-up: identification cache and bytecode
    runs: dict[Path, list[float]] = {repo: [] for repo in repos}
    for _ in range(args.repeat):
        for repo in repos:
            runs[repo].append(demo_cpu(repo, env))
    for repo in repos:
        print(f"{repo}: physinv demo process CPU s {json.dumps([round(x, 2) for x in runs[repo]])}")
        out["checkouts"][str(repo)]["demo_command_cpu_s"] = runs[repo]
    out["loadavg_at_end"] = list(os.getloadavg())
    print(f"load average {os.getloadavg()}")
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
