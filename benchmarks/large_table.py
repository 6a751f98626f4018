"""Memory and time of reading a large OpenSim table: physinv's read_table vs pandas.read_csv, side by side.

    python benchmarks/large_table.py [--mb 240] [--columns 100] [--keep FILE]

Writes a synthetic ``.sto`` (time + COLUMNS columns of 10-digit numbers, about MB megabytes), then
reads it in fresh subprocesses, one per reader, and prints each reader's peak resident memory
above the interpreter's baseline (same imports, file not read) as a multiple of the file size, and
its wall time. Both readers produce float64 arrays of the whole table; pandas' C parser
(``sep="\\t"``) is the reference for speed. Target (issue 17): physinv's peak <= 2x the file.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

READERS = {
    "physinv.read_table": "from physinv.io.sto import read_table\nt = read_table(path)\nshape = t.data.shape",
    "pandas.read_csv": ("import pandas as pd\ndf = pd.read_csv(path, sep='\\t', skiprows=n_header)\n"
                        "shape = df.to_numpy(dtype='float64').shape"),
}
CHILD = """
import json, resource, sys, time
import numpy as np, pandas as pd
import physinv.io.sto
path, n_header, run = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
shape = None
if run:
    exec(sys.argv[4])
wall = time.perf_counter() - t0
print(json.dumps({"peak_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "base_kb": base, "wall_s": wall,
                  "shape": shape}))
"""


def write_file(path: Path, mb: float, columns: int) -> int:
    """A .sto of about ``mb`` MB; returns the number of header lines before the labels."""
    row_bytes = 13 * (columns + 1)
    rows = int(mb * 1e6 / row_bytes)
    rng = np.random.default_rng(0)
    header = ["synthetic", "version=1", f"nRows={rows}", f"nColumns={columns + 1}", "inDegrees=no", "endheader"]
    with open(path, "w") as f:
        f.write("\n".join(header) + "\n")
        f.write("\t".join(["time"] + [f"c{j}" for j in range(columns)]) + "\n")
        step = 20_000
        for r0 in range(0, rows, step):
            n = min(step, rows - r0)
            block = np.column_stack([np.arange(r0, r0 + n) / 1000.0, rng.standard_normal((n, columns))])
            np.savetxt(f, block, fmt="%.10f", delimiter="\t")
    return len(header)


def measure(path: Path, n_header: int, code: str | None) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, str(path), str(n_header), "1" if code else "0", code or ""],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mb", type=float, default=240.0)
    ap.add_argument("--columns", type=int, default=100)
    ap.add_argument("--keep", default=None, help="write the table here (default: a temporary folder)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.keep) if args.keep else Path(tmp) / "large.sto"
        n_header = write_file(path, args.mb, args.columns)
        size = path.stat().st_size
        idle = measure(path, n_header, None)
        print(f"file {size / 1e6:.1f} MB, {args.columns + 1} columns; interpreter baseline "
              f"{idle['peak_kb'] / 1e3:.0f} MB (imports numpy, pandas, physinv.io.sto)")
        for name, code in READERS.items():
            r = measure(path, n_header, code)
            extra = (r["peak_kb"] - idle["peak_kb"]) * 1024
            print(f"{name:20s} peak above baseline {extra / 1e6:8.1f} MB = {extra / size:5.2f} x file, "
                  f"{r['wall_s']:6.2f} s, shape {r['shape']}")


if __name__ == "__main__":
    main()
