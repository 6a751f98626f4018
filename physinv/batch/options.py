"""The per-trial option columns of a batch manifest: what they turn into.

The columns, their values and defaults are the rows of :mod:`physinv.options` (the one table of
options; reference in docs/options.md). Every option is optional; an empty CSV cell means "not
set" (the YAML ``defaults`` or physinv's default applies). Kinds, by what they take part in:

* objective and settings options (part of the trial's content key);
* transforms t0, t1 (s), sample_rate (Hz) (part of the key); for OpenSim-input rows sample_rate is
  the import grid (default 100 Hz), for problem files a resampling;
* OpenSim import options for model/coordinates rows (part of the key);
* limits (not part of the key): time_limit_s (``time_limit``).
"""
from __future__ import annotations

from typing import Any, Mapping

from physinv.options import OPTIONS, parse_manifest_options
from physinv.settings import settings_from_options


def _of_kind(options: Mapping[str, Any], *kinds: str) -> dict[str, Any]:
    return {k: v for k, v in options.items() if k in OPTIONS and OPTIONS[k].kind in kinds}


def parse_options(raw: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Parse the option cells of one row by canonical name (unknown names are the caller's business)."""
    return parse_manifest_options(raw, where)


def build_settings(options: Mapping[str, Any], where: str = "trial") -> Any:
    """The `Settings` of a trial: physinv's defaults changed by the row's options, serial blocks.

    ``parallel`` is always False (the batch runs trials in parallel; no process pools nested in
    workers) and ``time_limit_s`` is left None (the runner sets it).
    """
    values = {**_of_kind(options, "objective", "settings"), "parallel": False}
    return settings_from_options(values, where=where)


def transforms(options: Mapping[str, Any]) -> dict[str, float]:
    """The problem transforms that are set: t0, t1 (s), sample_rate (Hz)."""
    return _of_kind(options, "transform")


def import_options(options: Mapping[str, Any], kind: str = "opensim") -> dict[str, Any]:
    """The import options that are set and apply to the row's kind: all of them for OpenSim inputs,
    the EMG channel map (``physinv.io.load.PROBLEM_FILE_OPTIONS``) for problem files."""
    from physinv.io.load import PROBLEM_FILE_OPTIONS

    opts = _of_kind(options, "import")
    return opts if kind == "opensim" else {k: v for k, v in opts.items() if k in PROBLEM_FILE_OPTIONS}
