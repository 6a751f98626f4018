"""Clinical-style post-processing of measured data and results (numpy/scipy only, no plotting).

* :mod:`~physinv.analysis.emg_processing` — raw EMG → band-pass, rectify, low-pass envelope, normalize;
* :mod:`~physinv.analysis.gait` — heel strike / toe off from the vertical GRF, % of gait cycle;
* :mod:`~physinv.analysis.emg_agreement` — EMG vs computed excitations: r, best lag, on/off timing;
* :mod:`~physinv.analysis.diagnostics` — reserves vs the 5 %-of-peak-moment guideline, peak forces, warnings;
* :mod:`~physinv.analysis.infeasibility` — why a solve is infeasible or reserve-dominated, and the fixes;
* :mod:`~physinv.analysis.trial` — all of the above for one Result (what the report shows).
"""
from __future__ import annotations

from physinv.analysis.diagnostics import RESERVE_GUIDELINE, peak_forces, reserve_check, run_warnings
from physinv.analysis.emg_agreement import EmgAgreement, EmgComparison, compare_emg, on_off
from physinv.analysis.emg_processing import EmgProcessing, process_emg, process_emg_file
from physinv.analysis.gait import (GaitCycle, GaitEvents, GaitTimeline, cycle_for_window, detect_gait_events,
                                   events_from_grf)
from physinv.analysis.infeasibility import Explanation, explain as explain_infeasibility
from physinv.analysis.trial import TrialAnalysis, analyze_result, gait_timeline

__all__ = [
    "EmgProcessing", "process_emg", "process_emg_file",
    "GaitEvents", "GaitCycle", "GaitTimeline", "detect_gait_events", "events_from_grf", "gait_timeline", "cycle_for_window",
    "Explanation", "explain_infeasibility",
    "EmgAgreement", "EmgComparison", "compare_emg", "on_off",
    "RESERVE_GUIDELINE", "reserve_check", "peak_forces", "run_warnings",
    "TrialAnalysis", "analyze_result",
]
