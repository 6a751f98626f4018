"""Every solve and import option, declared once.

Each :class:`Option` row says what the option is called in Python (``Settings`` field or import
keyword), on the command line and in a batch manifest, what values it takes ("expected … got …"
checks, scikit-learn style), its default, its unit and its help text. From this one table come

* the validation of :class:`physinv.settings.Settings` and its docstring,
* the argparse flags of ``physinv run``, ``demo``, ``import``, ``batch``, ``random-starts`` and
  ``identify`` (:func:`add_arguments`), with deprecated aliases that still work and say so,
* the option columns of a batch manifest (:func:`parse_manifest_options`),
* the options reference in ``docs/options.md`` (:func:`markdown_reference`, kept current by a test),
* the translation of option values into ``Settings`` (:func:`physinv.settings.settings_from_options`).

The option kinds: ``objective`` (turned into an :class:`~physinv.objective.Objective`),
``settings`` (a ``Settings`` field of the same name), ``transform`` (applied to the problem before
solving: time window, sample rate), ``import`` (OpenSim import) and ``limit`` (not part of a
batch trial's content key).
"""
from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

from physinv.errors import PhysinvInputError

SAMPLE_RATE_RANGE_HZ = (10.0, 2000.0)
"""Sample rates physinv accepts (Hz): below 10 Hz the activation dynamics (time constants of
10–70 ms) are not resolved; above 2 kHz a gait trial has tens of thousands of samples per block."""

OBJECTIVE_PRESETS = ("stress2", "stress3", "excitation", "activation", "mocoinverse", "metabolic", "metabolic:umberger",
                     "metabolic:umberger2003", "metabolic:bhargava")
ACTIVATIONS = ("degroote_fregly", "he", "linear")
SCHEMES = ("backward_euler", "trapezoidal", "midpoint", "exact_zoh")
INITIAL_CONDITIONS = ("steady", "free", "periodic")
PHASES = ("phase1", "phase2", "classical", "mso")
CONTRACTIONS = ("affine", "exact")
MODEL_PROCESSING = ("mocoinverse", "none")


# ----------------------------------------------------------------------------- value constraints
class Constraint:
    """What values an option takes: ``parse`` turns text or a typed value into the typed value."""

    metavar: str | None = None
    nargs: int | None = None

    def parse(self, value: Any, where: str) -> Any:  # pragma: no cover - interface
        raise NotImplementedError

    def describe(self) -> str:  # pragma: no cover - interface
        raise NotImplementedError


def _fail(where: str, expected: str, value: Any) -> PhysinvInputError:
    return PhysinvInputError(f"{where}: expected {expected}, got {value!r}")


@dataclass(frozen=True)
class Choice(Constraint):
    values: tuple[str, ...]

    def parse(self, value: Any, where: str) -> str:
        s = value.strip() if isinstance(value, str) else value
        if s not in self.values:
            raise _fail(where, f"one of {', '.join(self.values)}", value)
        return s

    def describe(self) -> str:
        return "one of " + ", ".join(f"`{v}`" for v in self.values)


@dataclass(frozen=True)
class Interval(Constraint):
    """A number in an interval; ``integer`` for whole numbers. Text is parsed, booleans refused."""

    lo: float = -math.inf
    hi: float = math.inf
    closed: str = "both"  # "both", "left", "right", "neither"
    integer: bool = False
    unit: str = ""

    def parse(self, value: Any, where: str) -> float | int:
        expected = self.describe()
        if isinstance(value, bool) or value is None or isinstance(value, (list, tuple, dict)):
            raise _fail(where, expected, value)
        try:
            x = float(value.strip()) if isinstance(value, str) else float(value)
        except (TypeError, ValueError):
            raise _fail(where, expected, value) from None
        if not math.isfinite(x):
            raise _fail(where, expected, value)
        if self.integer and x != int(x):
            raise _fail(where, expected, value)
        lo_ok = x >= self.lo if self.closed in ("both", "left") else x > self.lo
        hi_ok = x <= self.hi if self.closed in ("both", "right") else x < self.hi
        if not (lo_ok and hi_ok):
            raise _fail(where, expected, value)
        return int(x) if self.integer else x

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a number"
        if self.lo == -math.inf and self.hi == math.inf:
            rng = ""
        else:
            left = "[" if self.closed in ("both", "left") and self.lo != -math.inf else "("
            right = "]" if self.closed in ("both", "right") and self.hi != math.inf else ")"
            rng = f" in {left}{_num(self.lo)}, {_num(self.hi)}{right}"
        return f"{kind}{rng}{' ' + self.unit if self.unit else ''}"


def _num(x: float) -> str:
    return "-inf" if x == -math.inf else "inf" if x == math.inf else f"{x:g}"


def _items(value: Any) -> list[Any]:
    """Items of a list value: a YAML/Python list, or text separated by commas, semicolons, '+' or spaces."""
    if isinstance(value, (list, tuple)):
        return [x.strip() if isinstance(x, str) else x for x in value if not (isinstance(x, str) and not x.strip())]
    return [s for s in re.split(r"[,;+\s]+", str(value).strip()) if s]


@dataclass(frozen=True)
class Pair(Constraint):
    """Two numbers, each in ``item``'s interval (e.g. time constants)."""

    item: Interval
    names: tuple[str, str]
    nargs: int | None = 2

    def parse(self, value: Any, where: str) -> tuple[float, float]:
        items = _items(value)
        if len(items) != 2:
            raise _fail(where, f"two numbers {' '.join(self.names)} ({self.item.describe()} each)", value)
        return (self.item.parse(items[0], where), self.item.parse(items[1], where))

    @property
    def metavar(self) -> tuple[str, str]:  # type: ignore[override]
        return self.names

    def describe(self) -> str:
        return f"two numbers {' '.join(self.names)}, each {self.item.describe()}"


@dataclass(frozen=True)
class Subset(Constraint):
    """A non-empty subset of ``values`` (text: separated by commas, '+' or spaces)."""

    values: tuple[str, ...]

    def parse(self, value: Any, where: str) -> tuple[str, ...]:
        items = [str(x) for x in _items(value)]
        bad = [x for x in items if x not in self.values]
        if bad or not items or len(set(items)) != len(items):
            raise _fail(where, f"some of {', '.join(self.values)} (e.g. {'+'.join(self.values[:2])})", value)
        return tuple(items)

    def describe(self) -> str:
        return "some of " + ", ".join(f"`{v}`" for v in self.values) + " (comma- or '+'-separated)"


@dataclass(frozen=True)
class Flag(Constraint):
    """On/off. Text: true/false, yes/no, 1/0, on/off."""

    def parse(self, value: Any, where: str) -> bool:
        if isinstance(value, bool):
            return value
        s = str(value).strip().lower()
        if s in ("true", "yes", "1", "on"):
            return True
        if s in ("false", "no", "0", "off"):
            return False
        raise _fail(where, "true or false", value)

    def describe(self) -> str:
        return "true or false"


@dataclass(frozen=True)
class Parallel(Constraint):
    """True, False or "auto"."""

    def parse(self, value: Any, where: str) -> bool | str:
        if value == "auto" or (isinstance(value, str) and value.strip() == "auto"):
            return "auto"
        return Flag().parse(value, where)

    def describe(self) -> str:
        return "true, false or `auto`"


@dataclass(frozen=True)
class KeyValues(Constraint):
    """``KEY=VALUE`` items (repeatable flag; manifest: separated by ';'), values parsed by ``value``."""

    value: Callable[[str, str], Any]
    what: str = "KEY=VALUE"
    metavar: str | None = "KEY=VALUE"

    def parse(self, value: Any, where: str) -> dict[str, Any]:
        if isinstance(value, Mapping):
            return {str(k): v for k, v in value.items()}
        items = value if isinstance(value, (list, tuple)) else [s for s in re.split(r"[;\n]+", str(value))]
        out: dict[str, Any] = {}
        for item in items:
            item = str(item).strip()
            if not item:
                continue
            if "=" not in item:
                raise _fail(where, self.what, item)
            k, v = item.split("=", 1)
            out[k.strip()] = self.value(v.strip(), f"{where} {k.strip()}")
        return out

    def describe(self) -> str:
        return f"`{self.what}` items (repeat the flag; in a manifest separate them by ';')"


@dataclass(frozen=True)
class Text(Constraint):
    def parse(self, value: Any, where: str) -> str:
        if isinstance(value, (dict, list, tuple)) or value is None:
            raise _fail(where, "a single value", value)
        return str(value).strip()

    def describe(self) -> str:
        return "text"


@dataclass(frozen=True)
class CoordinateActuators(Constraint):
    """``COORD:FORCE[:MIN:MAX]`` items -> ``(coordinate, optimal force N or N·m, min control, max control)``."""

    metavar: str | None = "COORD:FORCE[:MIN:MAX]"

    def parse(self, value: Any, where: str) -> tuple[tuple[str, float, float, float], ...]:
        items = value if isinstance(value, (list, tuple)) else [s for s in re.split(r"[;\n]+", str(value))]
        out = []
        for item in items:
            if isinstance(item, (list, tuple)) and len(item) == 4:
                parts = [str(x) for x in item]
            else:
                parts = [x.strip() for x in str(item).split(":")]
            if parts == [""]:
                continue
            if len(parts) not in (2, 4) or not parts[0]:
                raise _fail(where, "COORD:FORCE or COORD:FORCE:MIN:MAX (e.g. lumbar_extension:100:-1:1)", item)
            force = Interval(0, math.inf, closed="neither").parse(parts[1], f"{where} {parts[0]} optimal force")
            lo, hi = (Interval().parse(x, f"{where} {parts[0]} control bound") for x in parts[2:]) if len(parts) == 4 \
                else (-1.0, 1.0)
            if not lo < hi:
                raise _fail(where, f"MIN < MAX for {parts[0]}", item)
            out.append((parts[0], force, lo, hi))
        return tuple(out)

    def describe(self) -> str:
        return "`COORD:FORCE[:MIN:MAX]` items (repeat the flag; in a manifest separate them by ';')"


def _ipopt_value(s: str, where: str) -> Any:
    """IPOPT option values: integers, numbers, else strings (IPOPT checks names and values)."""
    for conv in (int, float):
        try:
            return conv(s)
        except ValueError:
            pass
    return s


def _muscle_list(s: str, where: str) -> list[str]:
    return [m for m in re.split(r"[+,\s]+", s) if m]


# ----------------------------------------------------------------------------- the table
@dataclass(frozen=True)
class Option:
    """One option: its names, values, default, unit and help."""

    name: str
    """Python name: the ``Settings`` field, import keyword or transform; also the manifest column."""
    kind: str
    constraint: Constraint
    default: Any
    help: str
    unit: str = ""
    flag: str = ""
    """Command-line flag (default ``--`` + name with dashes)."""
    aliases: tuple[str, ...] = ()
    """Deprecated flags that still work (with a deprecation message)."""
    manifest_aliases: tuple[str, ...] = ()
    commands: tuple[str, ...] = ()
    """Commands that offer the flag."""
    nullable: bool = False
    """None (not set) is a valid value: the default is "the problem's own" or "none"."""
    repeatable: bool = False
    command_defaults: Mapping[str, Any] = field(default_factory=dict)
    in_manifest: bool = True
    """A batch manifest column (the batch itself decides ``parallel``)."""

    @property
    def cli_flag(self) -> str:
        return self.flag or "--" + self.name.replace("_", "-")

    def parse(self, value: Any, where: str) -> Any:
        if value is None and self.nullable:
            return None
        return self.constraint.parse(value, where)

    def default_for(self, command: str | None) -> Any:
        return self.command_defaults.get(command, self.default) if command else self.default

    def default_text(self, command: str | None = None) -> str:
        d = self.default_for(command)
        if d is None:
            return "none" if self.kind != "settings" or self.name not in ("time_constants",) else "the problem's"
        if isinstance(d, tuple) and not d:
            return "none"
        if isinstance(d, tuple):
            return " ".join(map(str, d)) if self.constraint.nargs else "+".join(map(str, d))
        if isinstance(d, bool):
            return str(d).lower()
        if isinstance(d, dict):
            return "none" if not d else ";".join(f"{k}={v}" for k, v in d.items())
        return f"{d:g}" if isinstance(d, float) else str(d)


SOLVE = ("demo", "run", "random-starts")
_OPTIONS: tuple[Option, ...] = (
    # --- objective
    Option("objective", "objective", Choice(OBJECTIVE_PRESETS), "stress2",
           "cost: stress2 = Σ(F/Fmax)² [P08 eq. 15]; stress3 = Σ(F/Fmax)³; excitation = Σu²; activation = Σa²; "
           "mocoinverse = ∫Σu² over excitations and actuator controls, as OpenSim MocoInverse; metabolic[:model] = "
           "the muscles' metabolic energy ∫ΣĖ dt in J (umberger = Umberger 2010, default; umberger2003 = OpenSim's "
           "default Umberger probe; bhargava = Bhargava 2004), seed 002's extended inverse dynamics. Actuator controls "
           "are always penalized (see actuator_weight)", commands=SOLVE),
    Option("actuator_weight", "objective", Interval(0, math.inf), None,
           "weight of the squared actuator controls (reserves, residuals, coordinate actuators); none = the "
           "objective's own (1)", commands=SOLVE, nullable=True),
    Option("emg_weight", "objective", Interval(0, math.inf), 0.0,
           "EMG tracking weight on muscles with EMG: adds Σ(u − EMG)² (0 = off). On the embedded trial 1 raises the "
           "median EMG correlation from 0.61 to 0.76 with reserves < 0.2 % of peak moments; 3 and more drive "
           "muscles to full activation", commands=SOLVE),
    Option("metabolic_weight", "objective", Interval(0, math.inf), 0.0,
           "adds the metabolic energy w·∫ΣĖ dt (J, model metabolic_model) to any objective, e.g. effort + metabolic "
           "(0 = off; the metabolic presets use 1)", commands=SOLVE),
    Option("metabolic_model", "objective", Choice(("umberger", "umberger2003", "bhargava")), None,
           "metabolic model of metabolic_weight (none = the preset's, else umberger)", commands=SOLVE, nullable=True),
    # --- settings
    Option("activation", "settings", Choice(ACTIVATIONS), "degroote_fregly",
           "activation dynamics of Phase II: degroote_fregly (OpenSim 4.6, the same physiology as MocoInverse), he "
           "(He et al. 1991, as [P08]) or linear", commands=SOLVE + ("identify",),
           command_defaults={"identify": "he"}),
    Option("smoothing", "settings", Interval(0, math.inf, closed="neither"), 0.1,
           "tanh smoothing b of the DeGrooteFregly activation dynamics (OpenSim 4.6 default 0.1)",
           commands=SOLVE + ("identify",)),
    Option("time_constants", "settings", Pair(Interval(0, 1.0, closed="right", unit="s"), ("TAU_ACT", "TAU_DEACT")),
           None, "activation and deactivation time constants for every muscle; none = the problem's own (identify: "
           "the activation model's defaults: he 0.011 0.068, degroote_fregly 0.015 0.060)", unit="s",
           commands=SOLVE + ("identify",), nullable=True),
    Option("scheme", "settings", Choice(SCHEMES), "backward_euler",
           "discretization of the activation dynamics, shared by identification and Phase II",
           commands=SOLVE + ("identify",)),
    Option("initial", "settings", Choice(INITIAL_CONDITIONS), "steady",
           "initial condition: steady a(t0) = u(t0) (as MocoInverse), free, or periodic a(t0) = a(t1)",
           commands=SOLVE),
    Option("identification_order", "settings", Interval(1, 2, integer=True), 1,
           "order of Phase I's identified linear activation model (1 as [P08]; 2 is available)",
           flag="--order", manifest_aliases=("order",), commands=SOLVE),
    Option("phases", "settings", Subset(PHASES), ("phase1", "phase2"),
           "programs to run: phase1 (convex), phase2 (exact, hot-started by phase1), classical (static optimization), "
           "mso (modified static optimization, seed 002: per frame, the previous frame's activations bound this "
           "frame's through the activation dynamics)",
           commands=SOLVE, command_defaults={"demo": PHASES[:3], "run": PHASES[:3]}),
    Option("reserves", "settings", Interval(0, 1e4, closed="right"), None,
           "add a reserve actuator of this optimal force on every muscle-driven dof that lacks one; none = the "
           "problem's actuators as they are", unit="N·m", commands=SOLVE, nullable=True),
    Option("contraction", "settings", Choice(CONTRACTIONS), "affine",
           "Phase II contraction model: affine F = v + w·a (exact for rigid tendons, as [P08]) or exact (compliant "
           "tendons get the implicit normalized-tendon-force dynamics of De Groote et al. 2016)", commands=SOLVE),
    Option("seed", "settings", Interval(0, 2**32 - 1, integer=True), 0,
           "seed of the identification experiment's signals", commands=SOLVE + ("identify",)),
    Option("parallel", "settings", Parallel(), "auto",
           "solve blocks in parallel processes: true, false or auto (when two or more blocks are large)",
           commands=SOLVE, in_manifest=False),
    Option("ipopt_options", "settings", KeyValues(_ipopt_value), {},
           "extra IPOPT options for Phase II, e.g. tol=1e-6 (checked when Phase II is built)",
           flag="--ipopt-option", commands=SOLVE, repeatable=True),
    Option("time_limit_s", "limit", Interval(0, math.inf, closed="neither"), None,
           "wall-time limit per solver phase and block (batch: each phase gets S, the whole trial is stopped at "
           "1.1·S + 15 s)", unit="s", flag="--time-limit", manifest_aliases=("time_limit",),
           commands=SOLVE + ("batch",), nullable=True),
    # --- transforms
    Option("t0", "transform", Interval(), None, "start of the time window", unit="s",
           commands=SOLVE + ("import",), nullable=True),
    Option("t1", "transform", Interval(), None, "end of the time window", unit="s",
           commands=SOLVE + ("import",), nullable=True),
    Option("sample_rate", "transform", Interval(*SAMPLE_RATE_RANGE_HZ, unit="Hz"), None,
           "sample rate of the solve grid: OpenSim inputs are imported at it (default 100 Hz), a problem file is "
           "resampled to it (default: its own rate); identify: the rate to identify at", unit="Hz",
           aliases=("--import-rate", "--fs"), manifest_aliases=("import_rate",),
           commands=SOLVE + ("import", "identify"), nullable=True),
    # --- OpenSim import
    Option("lowpass", "import", Interval(0, math.inf, closed="neither", unit="Hz"), None,
           "low-pass the kinematics before inverse dynamics (OpenSim users often use 6 Hz); none = unfiltered",
           unit="Hz", commands=("run", "import"), nullable=True),
    Option("model_processing", "import", Choice(MODEL_PROCESSING), "mocoinverse",
           "mocoinverse: rigid tendons, DeGrooteFregly muscles, residuals and 1 N·m reserves as OpenSim's "
           "exampleMocoInverse; none: the model as it is", commands=("run", "import")),
    Option("emg_map", "import", KeyValues(_muscle_list, "CHANNEL=MUSCLE[+MUSCLE]", metavar="CHANNEL=MUSCLE[+MUSCLE]"),
           {}, "map an EMG channel to muscles; default: by name", commands=("run", "import"), repeatable=True),
    Option("emg_side", "import", Choice(("r", "l")), None,
           "the leg the EMG was recorded on: channels named like muscles map to that side's muscles only; none = "
           "both sides", commands=("run", "import"), nullable=True),
    Option("coordinate_actuators", "import", CoordinateActuators(), (), "add a CoordinateActuator (e.g. lumbar_extension:100:-1:1 for a model without lumbar muscles)",
           flag="--coordinate-actuator", commands=("run", "import"), repeatable=True),
)
OPTIONS: dict[str, Option] = {o.name: o for o in _OPTIONS}
MANIFEST_KEYS: dict[str, Option] = {**{o.name: o for o in _OPTIONS if o.in_manifest},
                                    **{a: o for o in _OPTIONS if o.in_manifest for a in o.manifest_aliases}}


def options_for(command: str) -> list[Option]:
    """The options ``physinv COMMAND`` offers, in table order."""
    return [o for o in _OPTIONS if command in o.commands]


# ----------------------------------------------------------------------------- argparse
class _DeprecatedAlias(argparse.Action):
    """Store like the canonical flag; say once that the alias is deprecated."""

    def __init__(self, option_strings: Sequence[str], dest: str, canonical: str = "", **kw: Any) -> None:
        self.canonical = canonical
        super().__init__(option_strings, dest, **kw)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        if option_string and option_string != self.canonical:
            print(f"physinv: note: {option_string} is deprecated; use {self.canonical}", file=sys.stderr)
        if self.nargs == "*" or getattr(self, "_append", False):
            items = list(getattr(namespace, self.dest, None) or [])
            items.append(values)
            setattr(namespace, self.dest, items)
        else:
            setattr(namespace, self.dest, values)


def _help(o: Option, command: str) -> str:
    unit = f" ({o.unit})" if o.unit else ""
    text = f"{o.help}{unit}; {o.constraint.describe()}; default {o.default_text(command)}"
    return text.replace("`", "").replace("%", "%%")  # argparse formats help with %


def add_arguments(parser: argparse.ArgumentParser | Any, command: str, *,
                  kinds: Iterable[str] | None = None) -> None:
    """Add the flags of the options ``command`` offers, of the given kinds (default all).

    Values stay text until :func:`parsed_options` checks them, so every error names the flag."""
    wanted = set(kinds) if kinds is not None else None
    for o in options_for(command):
        if wanted is not None and o.kind not in wanted:
            continue
        names = [o.cli_flag, *o.aliases]
        kw: dict[str, Any] = {"dest": o.name, "default": None, "help": _help(o, command),
                              "action": _DeprecatedAlias, "canonical": o.cli_flag}
        if o.constraint.metavar is not None:
            kw["metavar"] = o.constraint.metavar
        elif isinstance(o.constraint, Choice):
            kw["metavar"] = "{" + ",".join(map(str, o.constraint.values)) + "}"
        else:
            kw["metavar"] = o.unit.upper().replace("·", "_") or o.name.upper()
        if o.constraint.nargs:
            kw["nargs"] = o.constraint.nargs
        action = parser.add_argument(*names, **kw)
        action._append = o.repeatable  # type: ignore[attr-defined]


def parsed_options(args: argparse.Namespace, command: str) -> dict[str, Any]:
    """The options given on the command line, parsed and checked (errors name the flag)."""
    out: dict[str, Any] = {}
    for o in options_for(command):
        raw = getattr(args, o.name, None)
        if raw is None:
            continue
        out[o.name] = o.parse(raw, o.cli_flag)
    _check_window(out, "command line")
    return out


def with_defaults(given: Mapping[str, Any], command: str | None = None) -> dict[str, Any]:
    """``given`` completed with the table's defaults (for ``command``'s own defaults where it has them)."""
    return {o.name: given.get(o.name, o.default_for(command)) for o in _OPTIONS}


def _check_window(values: Mapping[str, Any], where: str) -> None:
    t0, t1 = values.get("t0"), values.get("t1")
    if t0 is not None and t1 is not None and not t0 < t1:
        raise PhysinvInputError(f"{where}: t0 = {t0} s must be before t1 = {t1} s")


# ----------------------------------------------------------------------------- manifest
def _is_blank(v: Any) -> bool:
    return v is None or (isinstance(v, str) and not v.strip())


def parse_manifest_options(raw: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The option cells of one manifest row, by canonical name (blank cells dropped; aliases accepted)."""
    out: dict[str, Any] = {}
    for key, value in raw.items():
        o = MANIFEST_KEYS.get(key)
        if o is None or _is_blank(value):
            continue
        if o.name in out:
            raise PhysinvInputError(f"{where}: column {key!r} repeats {o.name!r} (give one of {o.name}, "
                                    f"{', '.join(o.manifest_aliases)})")
        out[o.name] = o.parse(value, f"{where}, column {key!r}")
    _check_window(out, where)
    return out


# ----------------------------------------------------------------------------- documentation
def markdown_reference() -> str:
    """The options reference (docs/options.md): one row per option, generated from the table."""
    lines = ["# Options", "",
             "Generated from `physinv/options.py` (the one table of options); a test keeps this file current.",
             "Every option has one name: the `Settings` field / manifest column (first column) and its command-line",
             "flag. Deprecated spellings still work and print a note.", "",
             "| name (manifest column) | flag | values | default | unit | commands | meaning |",
             "|---|---|---|---|---|---|---|"]
    for o in _OPTIONS:
        names = f"`{o.name}`" + "".join(f" (or `{a}`, deprecated)" for a in o.manifest_aliases)
        flags = f"`{o.cli_flag}`" + "".join(f" (`{a}` deprecated)" for a in o.aliases)
        lines.append(f"| {names} | {flags} | {o.constraint.describe()} | {o.default_text()} | {o.unit} | "
                     f"{', '.join(o.commands)} | {o.help} |")
    return "\n".join(lines) + "\n"


def settings_docstring() -> str:
    """The attribute list of the ``Settings`` docstring, generated from the table."""
    rows = []
    for o in _OPTIONS:
        if o.kind in ("settings", "limit"):
            unit = f" ({o.unit})" if o.unit else ""
            rows.append(f"    {o.name}: {o.help}{unit}; {o.constraint.describe()}; default {o.default_text()}.")
    rows.insert(0, "    objective: cost terms and weights (an Objective; CLI/manifest: objective, actuator_weight, "
                   "emg_weight, metabolic_weight, metabolic_model); default Σ (F/Fmax)² + Σ actuator control².")
    return "\n".join(rows)
