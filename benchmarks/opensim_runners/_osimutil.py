"""Helpers of the OpenSim runner scripts (imported only inside OpenSim processes)."""
from __future__ import annotations

import json
import os
import platform
import resource
import time

import numpy as np

TRIALS = ("3dwalking", "gait10dof")


def table_to_numpy(table):
    """TimeSeriesTable -> (t [N], labels [M], X [N, M])."""
    t = np.array(table.getIndependentColumn())
    labels = list(table.getColumnLabels())
    X = np.empty((len(t), len(labels)))
    for j, lab in enumerate(labels):
        col = table.getDependentColumn(lab)
        X[:, j] = [col[i] for i in range(col.size())]
    return t, labels, X


def write_csv(path, t, labels, X):
    with open(path, "w") as f:
        f.write("time," + ",".join(labels) + "\n")
        for i in range(len(t)):
            f.write(repr(float(t[i])) + "," + ",".join("%.10g" % v for v in X[i]) + "\n")


def table_to_csv(table, path):
    t, labels, X = table_to_numpy(table)
    write_csv(path, t, labels, X)
    return t, labels, X


def versions(osim):
    import scipy
    return dict(opensim=osim.__version__, opensim_build=osim.GetVersionAndDate(),
                python=platform.python_version(), numpy=np.__version__, scipy=scipy.__version__,
                platform=platform.platform(), cpu_count=os.cpu_count())


def usage():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return {"cpu_s": r.ru_utime + r.ru_stime, "peak_rss_mb": r.ru_maxrss / 1024.0}


def dump_json(path, d):
    tmp = str(path) + ".tmp"
    with open(tmp, "w") as f:
        json.dump(d, f, indent=1, default=str)
    os.replace(tmp, path)


class Timer:
    """``with T('name'):`` records wall seconds in ``T.t['name']``."""

    def __init__(self):
        self.t = {}

    def __call__(self, name):
        timer = self

        class _C:
            def __enter__(s):
                s.t0 = time.perf_counter()
                return s

            def __exit__(s, *a):
                timer.t[name] = time.perf_counter() - s.t0

        return _C()
