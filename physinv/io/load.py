"""One way from a user's inputs to the problem that is solved: a problem file or OpenSim inputs,
then the time window and sample rate. Used by ``physinv run``/``import``, batches and random-start
studies, so every entry point applies the same options in the same order.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

from physinv.errors import PhysinvInputError

DEFAULT_IMPORT_RATE_HZ = 100.0
"""Grid of an OpenSim import when no sample rate is given (the reference export's 0.01 s)."""

OPENSIM_INPUTS = ("model", "coordinates", "external_loads", "emg", "function_based_paths")


def import_problem(inputs: Mapping[str, Any], options: Mapping[str, Any], *, name: str | None = None,
                   output: str | os.PathLike | None = None, timeout_s: float = 1800.0) -> Any:
    """Import OpenSim ``inputs`` (model, coordinates, optional external_loads, emg,
    function_based_paths) with the import ``options`` (parsed, see :mod:`physinv.options`) into a
    :class:`~physinv.problem.Problem`, at ``options['sample_rate']`` (default 100 Hz) on
    [t0, t1] (s); saved to ``output`` when given."""
    from physinv.io.opensim.importer import import_trial
    from physinv.problem import Problem

    if not inputs.get("model") or not inputs.get("coordinates"):
        raise PhysinvInputError("an OpenSim import needs a model (.osim) and coordinates (.sto/.mot)")
    t0, t1 = options.get("t0"), options.get("t1")
    bundle = import_trial(
        inputs["model"], inputs["coordinates"], external_loads=inputs.get("external_loads"), emg=inputs.get("emg"),
        emg_map=options.get("emg_map") or None, function_based_paths=inputs.get("function_based_paths"),
        time_range=(t0, t1) if t0 is not None and t1 is not None else None,
        sample_rate=options.get("sample_rate") or DEFAULT_IMPORT_RATE_HZ, lowpass_hz=options.get("lowpass"),
        model_processing=options.get("model_processing") or "mocoinverse",
        extra_coordinate_actuators=list(options.get("coordinate_actuators") or ()) or None, timeout_s=timeout_s)
    problem = Problem.from_arrays(bundle, name=name or Path(inputs["coordinates"]).stem,
                                  source=str(inputs["coordinates"]))
    problem = window(problem, t0=t0, t1=t1)
    if output:
        problem.save(output)
    return problem


def window(problem: Any, *, t0: float | None = None, t1: float | None = None,
           sample_rate: float | None = None) -> Any:
    """``problem`` on [t0, t1] (s, None = its own ends), resampled to ``sample_rate`` (Hz) if given."""
    if t0 is not None or t1 is not None:
        problem = problem.time_slice(t0, t1)
    if sample_rate:
        problem = problem.resample(sample_rate)
    return problem


def load_problem(inputs: Mapping[str, Any], options: Mapping[str, Any], *, name: str | None = None,
                 save_import_to: str | os.PathLike | None = None, timeout_s: float = 1800.0) -> Any:
    """The problem to solve: ``inputs['problem']`` (a problem file, windowed and resampled by the
    transform options) or the OpenSim import of ``inputs`` (see :func:`import_problem`)."""
    from physinv.problem import Problem

    if inputs.get("problem"):
        p = Problem.load(inputs["problem"])
        return window(p, t0=options.get("t0"), t1=options.get("t1"), sample_rate=options.get("sample_rate"))
    return import_problem(inputs, options, name=name, output=save_import_to, timeout_s=timeout_s)
