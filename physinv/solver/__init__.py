"""The solve, in the order it runs: blocks → linearize (identification) → transcription →
prepare → phase1 → phase2 (and classical) → pipeline (``solve``: merged ``Result``).

Importing this package loads nothing heavy; each module imports its own solver (cvxpy, CasADi).
"""
from __future__ import annotations

import importlib
import threading
from typing import Any, Callable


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


def overlap_with_import(settings: Any) -> Callable[[dict], None]:
    """A listener for `physinv.io.opensim.progress.on_worker_facts` for a caller that will solve
    with ``settings`` what an OpenSim import returns: once a worker process runs, import the solver
    stack (`preload_in_background`; started only then, so that the parent's own work before the
    worker starts does not share the interpreter with it); once the worker reports the model's time
    constants and the grid's rate (after building the model, about half-way through an import), run
    the activation identification ``solve(problem, settings)`` will ask for in a daemon thread.

    The identification makes the pipeline's own call (`physinv.solver.linearize.identify_for_muscles`),
    whose results are cached in memory and on disk and whose lock makes the pipeline wait for a
    running identification rather than start a second one. A guess that misses (e.g.
    ``time_constants`` changed afterwards) costs only the thread's CPU: the pipeline identifies what
    it needs.
    """
    preloading, identifying = threading.Event(), threading.Event()

    def identify(pairs: list, fs: float) -> None:
        import numpy as np

        from physinv.solver.linearize import identify_for_muscles

        s = settings
        if s.time_constants is not None:
            pairs = [list(s.time_constants)]
        ta, td = (np.array([p[i] for p in pairs], dtype=float) for i in (0, 1))
        try:
            identify_for_muscles(s.activation, ta, td, s.smoothing, fs, s.scheme, s.identification_order, s.seed)
        except Exception:  # noqa: BLE001 - the pipeline's own call reports it, where it belongs
            pass

    def listener(facts: dict) -> None:
        if not preloading.is_set():
            preloading.set()
            preload_in_background()
        pairs, fs = facts.get("time_constants"), facts.get("sample_rate_hz")
        if identifying.is_set() or not pairs or not fs or "phase1" not in settings.phases:
            return
        identifying.set()
        threading.Thread(target=identify, args=(pairs, float(fs)), name="physinv-identify", daemon=True).start()

    return listener
