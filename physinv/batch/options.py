"""The per-trial option columns of a batch manifest: parsing, and what they turn into.

Every option is optional; an empty CSV cell means "not set" (the YAML ``defaults`` or physinv's
default applies). Values may be strings (CSV) or typed YAML values. Three kinds:

* settings (``Settings`` fields, part of the trial's content key): objective, actuator_weight,
  emg_weight, activation, smoothing, time_constants, scheme, initial, order, phases, reserves,
  seed, contraction;
* problem transforms (part of the key): t0, t1 (s), sample_rate (Hz);
* OpenSim import options for model/coordinates rows (part of the key): import_rate (Hz), lowpass
  (Hz), model_processing, emg_map;
* limits (not part of the key): time_limit (s).
"""
from __future__ import annotations

import math
import re
from dataclasses import replace
from typing import Any, Callable, Mapping

from physinv.errors import PhysinvInputError

OBJECTIVES = ("stress2", "stress3", "excitation", "activation", "mocoinverse")
ACTIVATIONS = ("degroote_fregly", "he", "linear")
MODEL_PROCESSING = ("mocoinverse", "none")

Parser = Callable[[Any, str], Any]


def _is_blank(v: Any) -> bool:
    return v is None or (isinstance(v, str) and not v.strip())


def _number(v: Any, where: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(v, bool):
        raise PhysinvInputError(f"{where}: expected a number, got {v!r}")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise PhysinvInputError(f"{where}: expected a number, got {v!r}") from None
    if not math.isfinite(x):
        raise PhysinvInputError(f"{where}: expected a finite number, got {v!r}")
    if positive and not x > 0:
        raise PhysinvInputError(f"{where}: must be > 0, got {v!r}")
    if nonnegative and not x >= 0:
        raise PhysinvInputError(f"{where}: must be >= 0, got {v!r}")
    return x


def _integer(v: Any, where: str) -> int:
    x = _number(v, where)
    if x != int(x):
        raise PhysinvInputError(f"{where}: expected an integer, got {v!r}")
    return int(x)


def _choice(choices: tuple[str, ...]) -> Parser:
    def parse(v: Any, where: str) -> str:
        s = str(v).strip()
        if s not in choices:
            raise PhysinvInputError(f"{where}: {v!r} is not one of {', '.join(choices)}")
        return s
    return parse


def _text(v: Any, where: str) -> str:
    if isinstance(v, (dict, list)):
        raise PhysinvInputError(f"{where}: expected a single value, got {v!r}")
    return str(v).strip()


def _list(v: Any) -> list[str]:
    """A list from a YAML list or a string separated by commas, semicolons, '+' or spaces."""
    if isinstance(v, (list, tuple)):
        return [str(x).strip() for x in v if str(x).strip()]
    return [s for s in re.split(r"[,;+\s]+", str(v).strip()) if s]


def _phases(v: Any, where: str) -> tuple[str, ...]:
    items = _list(v)
    bad = [p for p in items if p not in ("phase1", "phase2", "classical")]
    if bad or not items:
        raise PhysinvInputError(f"{where}: phases must be some of phase1, phase2, classical (e.g. 'phase1+phase2'), "
                                f"got {v!r}")
    return tuple(items)


def _time_constants(v: Any, where: str) -> tuple[float, float]:
    items = _list(v)
    if len(items) != 2:
        raise PhysinvInputError(f"{where}: expected two time constants TAU_ACT TAU_DEACT in s (e.g. '0.015 0.060'), "
                                f"got {v!r}")
    return (_number(items[0], where, positive=True), _number(items[1], where, positive=True))


def _emg_map(v: Any, where: str) -> dict[str, list[str]]:
    """``{channel: [muscles]}`` from a YAML mapping or 'CH=M1+M2; CH2=M3'."""
    if isinstance(v, Mapping):
        return {str(k): _list(m) for k, m in v.items()}
    out: dict[str, list[str]] = {}
    for item in re.split(r"[;\n]+", str(v)):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise PhysinvInputError(f"{where}: expected CHANNEL=MUSCLE[+MUSCLE]; ..., got {item!r}")
        ch, ms = item.split("=", 1)
        out[ch.strip()] = [m.strip() for m in ms.split("+") if m.strip()]
    return out


SETTINGS_OPTIONS: dict[str, Parser] = {
    "objective": _choice(OBJECTIVES),
    "actuator_weight": lambda v, w: _number(v, w, nonnegative=True),
    "emg_weight": lambda v, w: _number(v, w, nonnegative=True),
    "activation": _choice(ACTIVATIONS),
    "smoothing": lambda v, w: _number(v, w, positive=True),
    "time_constants": _time_constants,
    "scheme": _text,
    "initial": _text,
    "order": _integer,
    "phases": _phases,
    "reserves": lambda v, w: _number(v, w, positive=True),
    "seed": _integer,
    "contraction": _text,
}
TRANSFORM_OPTIONS: dict[str, Parser] = {
    "t0": lambda v, w: _number(v, w),
    "t1": lambda v, w: _number(v, w),
    "sample_rate": lambda v, w: _number(v, w, positive=True),
}
IMPORT_OPTIONS: dict[str, Parser] = {
    "import_rate": lambda v, w: _number(v, w, positive=True),
    "lowpass": lambda v, w: _number(v, w, positive=True),
    "model_processing": _choice(MODEL_PROCESSING),
    "emg_map": _emg_map,
}
LIMIT_OPTIONS: dict[str, Parser] = {
    "time_limit": lambda v, w: _number(v, w, positive=True),
}
OPTIONS: dict[str, Parser] = {**SETTINGS_OPTIONS, **TRANSFORM_OPTIONS, **IMPORT_OPTIONS, **LIMIT_OPTIONS}


def parse_options(raw: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Parse the option cells of one row (unknown names are the caller's business); blanks dropped."""
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key in OPTIONS and not _is_blank(value):
            out[key] = OPTIONS[key](value, f"{where}, column {key!r}")
    t0, t1 = out.get("t0"), out.get("t1")
    if t0 is not None and t1 is not None and not t0 < t1:
        raise PhysinvInputError(f"{where}: t0 = {t0} s must be before t1 = {t1} s")
    return out


def build_settings(options: Mapping[str, Any], where: str = "trial") -> Any:
    """The `Settings` of a trial: physinv's defaults changed by the settings options, serial blocks.

    ``parallel`` is always False (the batch runs trials in parallel; no process pools nested in
    workers) and ``time_limit_s`` is left None (the runner sets it).
    """
    from physinv.objective import Objective
    from physinv.settings import Settings

    obj = Objective.preset(options.get("objective", "stress2"))
    weights: dict[str, float] = {}
    if "actuator_weight" in options:
        weights["actuator"] = weights["reserve"] = options["actuator_weight"]
    if options.get("emg_weight"):
        weights["emg_tracking"] = options["emg_weight"]
    changes: dict[str, Any] = {"parallel": False}
    names = {"activation": "activation", "smoothing": "smoothing", "time_constants": "time_constants",
             "scheme": "scheme", "initial": "initial", "order": "identification_order", "phases": "phases",
             "reserves": "reserves", "seed": "seed", "contraction": "contraction"}
    for key, field_name in names.items():
        if key in options:
            changes[field_name] = options[key]
    try:
        if weights:
            obj = replace(obj, **weights)
        return Settings(objective=obj).replace(**changes)
    except PhysinvInputError as exc:
        raise PhysinvInputError(f"{where}: {exc}") from None


def transforms(options: Mapping[str, Any]) -> dict[str, float]:
    """The problem transforms that are set: t0, t1 (s), sample_rate (Hz)."""
    return {k: options[k] for k in TRANSFORM_OPTIONS if k in options}


def import_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """The OpenSim import options that are set (import_rate defaults to 100 Hz)."""
    out = {k: options[k] for k in IMPORT_OPTIONS if k in options}
    out.setdefault("import_rate", 100.0)
    return out
