"""Clinical-style post-processing of measured data and results (numpy/scipy only, no plotting).

* :mod:`~physinv.analysis.emg_processing` — raw EMG → band-pass, rectify, low-pass envelope, normalize;
* :mod:`~physinv.analysis.gait` — heel strike / toe off from the vertical GRF, % of gait cycle;
* :mod:`~physinv.analysis.emg_agreement` — EMG vs computed excitations: r, best lag, on/off timing;
* :mod:`~physinv.analysis.diagnostics` — reserves vs the 5 %-of-peak-moment guideline, peak forces, warnings;
* :mod:`~physinv.analysis.infeasibility` — why a solve is infeasible or reserve-dominated, and the fixes;
* :mod:`~physinv.analysis.trial` — all of the above for one Result (what the report shows).
"""
from __future__ import annotations

from physinv.lazy import lazy_exports

_EXPORTS = {
    "EmgProcessing": ("emg_processing", "EmgProcessing"), "process_emg": ("emg_processing", "process_emg"),
    "process_emg_file": ("emg_processing", "process_emg_file"),
    "GaitEvents": ("gait", "GaitEvents"), "GaitCycle": ("gait", "GaitCycle"), "GaitTimeline": ("gait", "GaitTimeline"),
    "detect_gait_events": ("gait", "detect_gait_events"), "events_from_grf": ("gait", "events_from_grf"),
    "cycle_for_window": ("gait", "cycle_for_window"), "gait_timeline": ("trial", "gait_timeline"),
    "Explanation": ("infeasibility", "Explanation"), "explain_infeasibility": ("infeasibility", "explain"),
    "EmgAgreement": ("emg_agreement", "EmgAgreement"), "EmgComparison": ("emg_agreement", "EmgComparison"),
    "compare_emg": ("emg_agreement", "compare_emg"), "on_off": ("emg_agreement", "on_off"),
    "RESERVE_GUIDELINE": ("diagnostics", "RESERVE_GUIDELINE"), "reserve_check": ("diagnostics", "reserve_check"),
    "peak_forces": ("diagnostics", "peak_forces"), "run_warnings": ("diagnostics", "run_warnings"),
    "TrialAnalysis": ("trial", "TrialAnalysis"), "analyze_result": ("trial", "analyze_result"),
}
"""What the package exports (name -> (module, attribute)), imported on first use: the demo needs
``infeasibility`` and ``metabolics`` (and ``emg_agreement``, for the EMG-tracking summary) and no
longer loads ``gait``, ``trial`` and ``emg_processing`` (2.7 + 5.3 + 1.9 ms of its imports in
``python -X importtime -m physinv demo --json --quiet --out DIR``, load ~5)."""

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, {k: (f"physinv.analysis.{m}", a) for k, (m, a) in _EXPORTS.items()},
                                    globals())
