"""Calibrate, then execute: EMG scale factors (and delays) fitted on a subject's calibration trials,
saved to a small JSON file and applied to the subject's other trials and batches.

    physinv calibrate-emg TRIAL1.npz [TRIAL2.npz ...] --emg-weight 50 --output scales.json [--emg-fit-delays]
    physinv run TRIAL3.npz --emg-weight 50 --emg-scales scales.json

Each calibration trial is solved with the scale factors free (bounds ``EmgTracking.scale_bounds``);
the file keeps every trial's fitted values and, as the subject's scales, their mean (the spread is
in the file: a large one says the trials disagree). Executing with the file fixes those scale
factors (and delays): they are no longer decision variables.

Delays (``fit_delays``): per tracked channel, a coordinate search over d = 0, h, 2h, ... ≤ 100 ms
(h the sample period), each candidate scored by the Phase I optimum with the other channels at
their current delays; candidates are compared on the same samples (the first 100 ms are left out
of the term while searching). One sweep over the channels, then the trial is solved in full with
the chosen delays.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import replace
from typing import Any, Callable, Sequence

import numpy as np

from physinv.emg_tracking import MAX_DELAY_S, EmgTracking, emg_active, tracked_channels
from physinv.errors import PhysinvInputError
from physinv.io.emg_scales import FORMAT, VERSION



def _with_emg(settings: Any, **changes: Any) -> Any:
    obj = settings.objective
    return settings.replace(objective=replace(obj, emg=replace(obj.emg, **changes)))


def fit_delays(problem: Any, settings: Any, progress: Callable[[str], None] | None = None) -> dict[str, float]:
    """Per tracked channel, the delay (s) in [0, 0.1] whose Phase I optimum is lowest (module docstring)."""
    from physinv.solver.pipeline import solve

    opt: EmgTracking = settings.objective.emg
    e = problem.emg
    chans = tracked_channels(opt, e.channels, e.muscle_map, problem.name)
    h = problem.sample_period
    grid = np.arange(0.0, MAX_DELAY_S + 1e-9, h)
    delays = dict(opt.delays)
    base = _with_emg(settings.replace(phases=("phase1",)), reference=False, exclude_before_s=MAX_DELAY_S)
    for c in chans:
        scores = []
        for d in grid:
            trial = {**delays, c: float(d)}
            r = solve(problem, _with_emg(base, delays=tuple(trial.items())))
            scores.append(r.objective if r.success else np.inf)
        best = int(np.argmin(scores))
        delays[c] = float(grid[best])
        if progress:
            progress(f"delay of {c}: {1000 * delays[c]:.0f} ms (Phase I objective {scores[best]:.6g})")
    return {c: delays[c] for c in chans}


def calibrate(problems: Sequence[Any], settings: Any, *, fit_delay: bool = False,
              progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Fit EMG scale factors (and delays) on ``problems`` (one subject's trials) -> calibration document."""
    from physinv.solver.pipeline import solve

    if not emg_active(settings.objective):
        raise PhysinvInputError("calibrate-emg needs EMG tracking: give a tracking weight (--emg-weight W > 0) or "
                                "--emg-mode constrained")
    opt: EmgTracking = settings.objective.emg
    if opt.scales:
        raise PhysinvInputError("calibrate-emg fits the scale factors: do not fix them (--emg-scales) at the same time")
    trials = []
    for p in problems:
        s = settings
        delays = dict(opt.delays)
        if fit_delay:
            delays = fit_delays(p, s, progress)
            s = _with_emg(s, delays=tuple(delays.items()))
        r = solve(p, _with_emg(s, reference=False), progress=progress)
        if not r.success:
            raise PhysinvInputError(f"calibration trial {p.name!r} did not solve (status {r.status}); its scale factors "
                                    "are not usable: check the trial (physinv run) before calibrating on it")
        scales: dict[str, float] = {}
        for b in r.blocks:
            scales.update(b.emg_scales)
        trials.append({"name": p.name, "time_range_s": [float(p.time[0]), float(p.time[-1])], "scales": scales,
                       "delays_s": {c: delays.get(c, 0.0) for c in tracked_channels(opt, p.emg.channels, p.emg.muscle_map)},
                       "status": r.status, "objective": r.objective,
                       "tracked_median_r": (r.emg_tracking or {}).get("tracked_median_r")})
    groups = sorted({g for t in trials for g in t["scales"]})
    scales = {g: float(np.mean([t["scales"][g] for t in trials if g in t["scales"]])) for g in groups}
    spread = {g: float(np.ptp([t["scales"][g] for t in trials if g in t["scales"]])) for g in groups}
    chans = sorted({c for t in trials for c in t["delays_s"]})
    delays = {c: float(np.mean([t["delays_s"][c] for t in trials if c in t["delays_s"]])) for c in chans}
    import physinv

    return {"format": FORMAT, "version": VERSION, "scales": scales, "scale_spread": spread, "delays_s": delays,
            "scale_groups": {g: list(cs) for g, cs in opt.scale_groups},
            "fitted_with": {"mode": opt.mode, "weight": settings.objective.emg_tracking,
                            "scale_bounds": list(opt.scale_bounds), "delays_fitted": fit_delay,
                            "objective": {k: v for k, v in settings.objective.to_dict().items() if k != "emg"}},
            "trials": trials, "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "physinv_version": physinv.__version__}


