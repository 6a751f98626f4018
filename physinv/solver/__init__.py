"""The solve, in the order it runs: blocks → linearize (identification) → transcription →
prepare → phase1 → phase2 (and classical) → pipeline (``solve``: merged ``Result``).

Importing this package loads nothing heavy; each module imports its own solver (cvxpy, CasADi).
"""
from __future__ import annotations

import importlib
import threading


PRELOADED = ("physinv.solver.pipeline", "physinv.solver.phase2", "scipy.signal", "scipy.optimize")
"""What `preload_in_background` imports: the pipeline with Phase I (cvxpy) and Phase II (CasADi),
and what an identification that is not cached yet imports (``identification`` loads scipy.signal
and scipy.optimize only when it runs: ~0.5 s that a cached identification never pays)."""


def _import_all(modules: tuple[str, ...]) -> None:
    for m in modules:
        importlib.import_module(m)


def preload_in_background() -> threading.Thread:
    """Import the solver stack (cvxpy with Clarabel, CasADi: about 1 s of CPU) in a daemon thread.

    For a caller about to wait on something else, e.g. the OpenSim import worker, a separate
    process: the imports then overlap the wait instead of following it. Importing is thread-safe;
    a later ``import`` of the same modules in the main thread waits for this one to finish.
    """
    thread = threading.Thread(target=_import_all, args=(PRELOADED,), name="physinv-preload-solver", daemon=True)
    thread.start()
    return thread
