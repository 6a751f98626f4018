"""Every solve and import option, declared once.

Each :class:`Option` row says what the option is called in Python (a field of ``Settings`` or
``ImportOptions``), on the command line and in a batch manifest, what values it takes ("expected … got …"
checks, scikit-learn style), its default, its unit and its help text. From this one table come

* the validation of :class:`physinv.settings.Settings` and
  :class:`physinv.io.import_options.ImportOptions` (:func:`check_fields`) and their docstrings,
* the argparse flags of ``physinv run``, ``demo``, ``import``, ``batch``, ``random-starts`` and
  ``identify`` (:func:`add_arguments`), with deprecated aliases that still work and say so,
* the option columns of a batch manifest (:func:`parse_manifest_options`),
* the options reference in ``docs/options.md`` (:func:`markdown_reference`, kept current by a test),
* the translation of option values into ``Settings`` (:func:`physinv.settings.settings_from_options`).

The option kinds: ``objective`` (turned into an :class:`~physinv.objective.Objective`),
``settings`` (a ``Settings`` field of the same name), ``transform`` (applied to the problem before
solving: time window, sample rate; also ``ImportOptions`` fields, the import's grid), ``import``
(an ``ImportOptions`` field) and ``limit`` (a ``Settings`` field not part of a batch trial's
content key). tests/core/test_option_fields.py checks that rows and fields agree. The word lists
come from the modules that implement them (`physinv.physiology`, `physinv.objective`,
`physinv.emg_tracking`, `physinv.import_vocabulary`).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import re
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

from physinv.emg_tracking import MODES as EMG_MODES
from physinv.errors import PhysinvInputError
from physinv.import_vocabulary import (
    ASSEMBLY_MODES,
    EXCITATION_FLOORS,
    GROUND_FORCES,
    MODEL_PROCESSING,
    MUSCLE_PATHS,
)
from physinv.muscle_model import MUSCLE_MODELS
from physinv.objective import METABOLIC_MODELS, PRESETS as OBJECTIVE_PRESETS
from physinv.physiology.activation import ACTIVATIONS
from physinv.physiology.curve_variants import CURVES
from physinv.physiology.discretization import INITIAL_CONDITIONS, SCHEMES
from physinv.status import SOLVE_PHASES
from physinv.plausibility import DEFAULT_TIME_LIMIT_S, SAMPLE_RATE_RANGE_HZ

# the programs (physinv.status.Phase owns them) and Phase II's contraction models
PHASES = tuple(p.value for p in SOLVE_PHASES)
CONTRACTIONS = ("auto", "affine", "exact")
# the certificate of Phase II's solution (physinv.certify.MODES, and none)
CERTIFY_MODES = ("none", "bound", "global")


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
class OrNone(Constraint):
    """``item``'s values, or the words none/off for "no value" (e.g. no time limit)."""

    item: Constraint

    def parse(self, value: Any, where: str) -> Any:
        if isinstance(value, str) and value.strip().lower() in ("none", "off"):
            return None
        return self.item.parse(value, where)

    def describe(self) -> str:
        return f"{self.item.describe()}, or `none`"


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
    """``COORD:FORCE[:MIN:MAX]`` items -> ``(coordinate, optimal force N or N·m, min control, max control)``.

    From Python an item may also be a sequence ``(coordinate, force[, min, max[, name]])``, a mapping
    or an object with those fields (``CoordinateActuatorSpec``); a given name is kept as a fifth item."""

    metavar: str | None = "COORD:FORCE[:MIN:MAX]"

    def parse(self, value: Any, where: str) -> tuple[tuple, ...]:
        items = value if isinstance(value, (list, tuple)) else [s for s in re.split(r"[;\n]+", str(value))]
        out = []
        for item in items:
            parts, name = self._parts(item)
            if parts == [""]:
                continue
            if len(parts) not in (2, 4) or not parts[0]:
                raise _fail(where, "COORD:FORCE or COORD:FORCE:MIN:MAX (e.g. lumbar_extension:100:-1:1)", item)
            force = Interval(0, math.inf, closed="neither").parse(parts[1], f"{where} {parts[0]} optimal force")
            lo, hi = (Interval().parse(x, f"{where} {parts[0]} control bound") for x in parts[2:]) if len(parts) == 4 \
                else (-1.0, 1.0)
            if not lo < hi:
                raise _fail(where, f"MIN < MAX for {parts[0]}", item)
            out.append((parts[0], force, lo, hi) + ((name,) if name else ()))
        return tuple(out)

    @staticmethod
    def _parts(item: Any) -> tuple[list[str], str | None]:
        """(text fields, name or None) of one item."""
        if isinstance(item, Mapping) or hasattr(item, "coordinate"):
            get = item.get if isinstance(item, Mapping) else (lambda k, d=None: getattr(item, k, d))
            bounds = [] if get("min_control") is None and get("max_control") is None else \
                [get("min_control", -1.0), get("max_control", 1.0)]
            return [str(x) for x in [get("coordinate", ""), get("optimal_force", ""), *bounds]], get("name")
        if isinstance(item, (list, tuple)):
            parts = list(item)
            name = parts.pop() if len(parts) == 5 else None
            return [str(x).strip() for x in parts], (str(name) if name else None)
        return [x.strip() for x in str(item).split(":")], None

    def describe(self) -> str:
        return "`COORD:FORCE[:MIN:MAX]` items (repeat the flag; in a manifest separate them by ';')"


@dataclass(frozen=True)
class ExcitationFloor(Constraint):
    """``auto``, ``model`` or a number in [0, 1) (the importer's ``excitation_floor``)."""

    metavar: str | None = "auto|model|U"

    def parse(self, value: Any, where: str) -> str | float:
        if isinstance(value, str) and value.strip() in EXCITATION_FLOORS:
            return value.strip()
        try:
            return Interval(0, 1, closed="left").parse(value, where)
        except PhysinvInputError:
            raise _fail(where, self.describe(), value) from None

    def describe(self) -> str:
        return ", ".join(f"`{w}`" for w in EXCITATION_FLOORS) + " or a number in [0, 1)"


@dataclass(frozen=True)
class Residuals(Constraint):
    """``auto`` or ``F[:M]`` -> the importer's residuals: "auto" or (rotational M N·m, translational F N, bound 1)."""

    metavar: str | None = "auto|F[:M]"
    default_moment_Nm: float = 250.0

    def parse(self, value: Any, where: str) -> str | tuple[float, float, float]:
        expected = "auto, F or F:M (translational N, rotational N·m, each > 0; e.g. 400:300)"
        if isinstance(value, (list, tuple)):
            if len(value) != 3:
                raise _fail(where, "(rotational N·m, translational N, bound)", value)
            return tuple(Interval(0, math.inf, closed="neither").parse(x, where) for x in value)  # type: ignore[return-value]
        text = str(value).strip()
        if text.lower() == "auto":
            return "auto"
        parts = text.split(":")
        if not 1 <= len(parts) <= 2:
            raise _fail(where, expected, value)
        try:
            vals = [Interval(0, math.inf, closed="neither").parse(x, where) for x in parts]
        except PhysinvInputError:
            raise _fail(where, expected, value) from None
        return (vals[1] if len(vals) == 2 else self.default_moment_Nm, vals[0], 1.0)

    def describe(self) -> str:
        return ("`auto` (each root dof's residual = 1.2 × its peak inverse-dynamics force or moment) or `F[:M]` "
                "(F N on translations, M N·m on rotations, controls ±1)")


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


@dataclass(frozen=True)
class Names(Constraint):
    """Names (e.g. EMG channels), text separated by commas, '+' or spaces."""

    metavar: str | None = "NAME[,NAME...]"

    def parse(self, value: Any, where: str) -> tuple[str, ...]:
        items = tuple(str(x) for x in _items(value))
        if not items:
            raise _fail(where, "one or more names", value)
        return items

    def describe(self) -> str:
        return "names separated by commas"


@dataclass(frozen=True)
class TendonCompliance(Constraint):
    """``none``, ``all``, ``auto`` or muscle names / glob patterns (``physinv.tendon_compliance``)."""

    metavar: str | None = "none|all|auto|MUSCLE[,MUSCLE...]"

    def parse(self, value: Any, where: str) -> Any:
        from physinv.tendon_compliance import parse_tendon_compliance

        return parse_tendon_compliance(value, where)

    def describe(self) -> str:
        return "`none`, `all`, `auto` or muscle names / glob patterns separated by commas"


def _delay(s: str, where: str) -> float:
    return Interval(0.0, 0.1, unit="s").parse(s, where)


def _positive(s: str, where: str) -> float:
    return Interval(0.0, math.inf, closed="neither").parse(s, where)


# ----------------------------------------------------------------------------- the table
@dataclass(frozen=True)
class Option:
    """One option: its names, values, default, unit and help."""

    name: str
    """Python name: the ``Settings`` or ``ImportOptions`` field; also the manifest column."""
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
            return "none" if self.kind != "settings" or self.name not in ("time_constants", "tendon_compliance") else "the problem's"
        if isinstance(d, tuple) and not d:
            return "none"
        if isinstance(d, tuple):
            return " ".join(map(str, d)) if self.constraint.nargs else "+".join(map(str, d))
        if isinstance(d, bool):
            return str(d).lower()
        if isinstance(d, dict):
            return "none" if not d else ";".join(f"{k}={v}" for k, v in d.items())
        return f"{d:g}" if isinstance(d, float) else str(d)


SOLVE = ("demo", "run", "random-starts", "calibrate-emg")
EMG_SOLVE = SOLVE
EMG_MAP = ("run", "import", "demo", "calibrate-emg")
_OPTIONS: tuple[Option, ...] = (
    # --- objective
    Option("objective", "objective", Choice(OBJECTIVE_PRESETS), "activation",
           "cost: stress2 = Σ(F/Fmax)² [P08 eq. 15]; stress3 = Σ(F/Fmax)³; excitation = Σu²; activation = Σa²; "
           "mocoinverse = ∫Σu² over excitations and actuator controls, as OpenSim MocoInverse; metabolic[:model] = "
           "the muscles' metabolic energy ∫ΣĖ dt in J (umberger = Umberger 2010, default; umberger2003 = OpenSim's "
           "default Umberger probe; bhargava = Bhargava 2004), the extended inverse dynamics of Ackermann & Schiehlen 2009. Actuator controls "
           "are always penalized (see actuator_weight)", commands=SOLVE),
    Option("actuator_weight", "objective", Interval(0, math.inf), None,
           "weight of the squared actuator controls (reserves, residuals, coordinate actuators); none = the "
           "objective's own (1)", commands=SOLVE, nullable=True),
    Option("emg_weight", "objective", Interval(0, math.inf), 0.0,
           "EMG tracking weight w (0 = off): adds w·Σ_k q_k Σ (u − s·EMG)² over the tracked channels' muscles, s a "
           "fitted scale factor per channel, q_k = 1 per sample with the stress costs, the trapezoidal rule in "
           "seconds with the mocoinverse objective (then w means what MocoControlTrackingGoal's weight means); see "
           "physinv.emg_tracking", commands=EMG_SOLVE),
    Option("emg_mode", "objective", Choice(EMG_MODES), "tracking",
           "tracking: effort + weighted least squares on u − s·EMG; constrained: |u − s·EMG| <= emg_band on the "
           "tracked muscles (plus least squares if emg_weight > 0); hybrid: tracked muscles follow their EMG (least "
           "squares, no effort term), the others minimize effort", commands=EMG_SOLVE),
    Option("emg_track", "objective", Names(metavar="CH[,CH...]"), None,
           "EMG channels to track; none = every mapped channel (the other mapped channels are only compared)",
           commands=EMG_SOLVE, nullable=True),
    Option("emg_scale_bounds", "objective", Pair(Interval(0, math.inf, closed="neither"), ("LO", "HI")), (0.01, 1.0),
           "bounds of the fitted EMG scale factors (as MocoInverse's addScaleFactor)", commands=EMG_SOLVE),
    Option("emg_scale_groups", "objective", KeyValues(_muscle_list, "NAME=CH[,CH]", metavar="NAME=CH[,CH]"), {},
           "EMG channels sharing one scale factor; default one per channel", flag="--emg-scale-group",
           commands=EMG_SOLVE, repeatable=True),
    Option("emg_scales", "objective", Text(), None,
           "fixed EMG scale factors and delays from a `physinv calibrate-emg --output FILE` file (calibrate, then "
           "execute); a manifest path is relative to the working folder, its values enter the content key",
           commands=("demo", "run", "random-starts"), nullable=True),
    Option("emg_delays", "objective", KeyValues(_delay, "CH=SECONDS", metavar="CH=SECONDS"), {},
           "electromechanical delay of an EMG channel in [0, 0.1] s: u(t) is compared with EMG(t − d)",
           flag="--emg-delay", commands=EMG_SOLVE, repeatable=True),
    Option("emg_band", "objective", Interval(0, math.inf, closed="neither"), 0.1,
           "half-width of the constrained mode's band (excitation units)", commands=EMG_SOLVE),
    Option("emg_per_duration", "objective", Flag(), False,
           "divide the tracking term by the trial duration (s), so the weight does not grow with its length",
           commands=EMG_SOLVE),
    Option("emg_reference", "objective", Flag(), True,
           "with EMG tracking, also solve without EMG to report what tracking cost (effort, reserves) and the "
           "effort-only agreement", commands=EMG_SOLVE),
    Option("metabolic_weight", "objective", Interval(0, math.inf), 0.0,
           "adds the metabolic energy w·∫ΣĖ dt (J, model metabolic_model) to any objective, e.g. effort + metabolic "
           "(0 = off; the metabolic presets use 1)", commands=SOLVE),
    Option("metabolic_model", "objective", Choice(tuple(METABOLIC_MODELS)), None,
           "metabolic model of metabolic_weight (none = the preset's, else umberger)", commands=SOLVE, nullable=True),
    # --- settings
    Option("activation", "settings", Choice(ACTIVATIONS), "degroote_fregly",
           "activation dynamics of Phase II: degroote_fregly (OpenSim 4.6, the same physiology as MocoInverse), he "
           "(He et al. 1991, as [P08]), linear, h2 (the muscle-model comparison's 15/50 ms switch), audu (Audu's calcium and active "
           "state), hatze (Hatze's length-dependent active state) or hatze2 (with recruitment as a second control)",
           commands=SOLVE + ("identify",),
           command_defaults={"identify": "he"}),
    Option("smoothing", "settings", Interval(0, math.inf, closed="neither"), 0.1,
           "tanh smoothing b of the DeGrooteFregly activation dynamics (OpenSim 4.6 default 0.1)",
           commands=SOLVE + ("identify",)),
    Option("time_constants", "settings", Pair(Interval(0, 1.0, closed="right", unit="s"), ("TAU_ACT", "TAU_DEACT")),
           None, "activation and deactivation time constants for every muscle; none = the problem's own (identify: "
           "the activation model's defaults: he 0.011 0.068, degroote_fregly 0.015 0.060); the calcium models audu, "
           "hatze, hatze2 take the first as 1/(calcium rate), none = their own 1/11.25 s", unit="s",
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
           "mso (modified static optimization, Ackermann & Schiehlen 2009: per frame, the previous frame's activations bound this "
           "frame's through the activation dynamics)",
           commands=SOLVE, command_defaults={"demo": PHASES[:3], "run": PHASES[:3]}),
    Option("reserves", "settings", Interval(0, 1e4, closed="right"), None,
           "add a reserve actuator of this optimal force on every muscle-driven dof that lacks one; none = the "
           "problem's actuators as they are. OpenSim inputs: also the optimal force of the unbounded reserves the "
           "import puts on every coordinate without an actuator (none = 1 N·m, as MocoInverse)", unit="N·m",
           commands=SOLVE + ("import",), nullable=True),
    Option("contraction", "settings", Choice(CONTRACTIONS), "auto",
           "contraction model of compliant tendons: exact = their normalized tendon force is a state, with linear "
           "identified dynamics in Phase I and the implicit dynamics of De Groote et al. 2016 in Phase II; affine = "
           "the static line F = v + w·a in both phases (as [P08]; exact for rigid tendons); auto = exact when a "
           "tendon is compliant", commands=SOLVE),
    Option("tendon_compliance", "settings", TendonCompliance(), None,
           "which tendons are compliant: none, all, auto (tendons that stretch by >= 10 % of the optimal fiber "
           "length at maximum isometric force, ε0·l_TS/l_opt, and every muscle a rigid tendon cannot represent on "
           "this trial: lmt <= tendon slack length or the fiber outside 0.2–1.8 optimal lengths), or muscle names and "
           "glob patterns (soleus*,gas*); not set = the problem's own (an OpenSim import with mocoinverse processing: "
           "rigid). See physinv.tendon_compliance", commands=SOLVE, nullable=True),
    Option("curves", "settings", Choice(CURVES), "degroote_fregly",
           "fiber force-length and force-velocity curves and, for compliant tendons, the tendon curve: degroote_fregly "
           "(De Groote et al. 2016, as OpenSim), audu (Audu & Davy's Model 3: Gaussian force-length, Hill "
           "force-velocity yielding to 1.33, exponential series element) or hatze (the same force-length, Hatze's "
           "tanh force-velocity and exponential series element). See physinv.physiology.curve_variants",
           commands=SOLVE),
    Option("muscle_model", "settings", Choice(MUSCLE_MODELS), None,
           "how much muscle physiology (the rungs of the muscle-model ladder, physinv.muscle_model): h1 = compliant "
           "tendons (tendon_compliance, default all) + passive fiber forces + activation dynamics; mixed = h1 for "
           "tendons longer than the optimal fiber length, h2 for the others; h2 = rigid tendons + passive fiber forces "
           "+ activation dynamics; h3 = as h2 with a = u (no activation dynamics); np = F = F0·a (no "
           "force-length-velocity, a = u); mtg = one torque generator per dof and direction, T = a·Tmax(θ, θ̇), fitted "
           "to the model's own muscles at full activation; not set = the problem's own physiology (an OpenSim import "
           "with mocoinverse processing: rigid tendons, no passive fiber forces, activation dynamics)",
           commands=SOLVE, nullable=True),
    Option("synergies", "settings", Interval(1, 50, integer=True), None,
           "constrain the activations to N muscle synergies per block, a = W·s (W non-negative, each synergy's "
           "weights summing to 1, from non-negative matrix factorization of the block's activations solved without "
           "synergies; s >= 0 a decision quantity); none = no synergies", commands=SOLVE, nullable=True),
    Option("precise", "settings", Flag(), False,
           "Phase I at Clarabel's tolerances 1e-8 (the historical setting) instead of the measured defaults 1e-4 "
           "(and a duality gap of 1e-1, feasibility 2e-4 when Phase II follows: Phase I only hot-starts Phase II, whose optimum stays "
           "within 1e-5 relative; IPOPT keeps tol 1e-8 either way, see benchmarks/results/tolerances.json and "
           "phase1_hot_start_models.json)", commands=SOLVE),
    Option("certify", "settings", Choice(CERTIFY_MODES), "bound",
           "a certificate of each block's Phase II solution (physinv.certify, docs/METHOD.md): bound = a lower "
           "bound on the global optimum of Phase II's program and the certified gap (Phase II objective − "
           "bound)/objective, in summary.json and the console: the Lagrangian of a convex relaxation at "
           "multipliers fitted at Phase II's point (9–19 % of the CPU time of Phase I + II on the demo legs, "
           "gait10dof and the imported moco3dwalking legs, gaps <= 6.7e-4), and where that leaves more than "
           "--certify-gap the relaxation solved by Clarabel and a chain dual (GC5 ss1 3.4x, He dynamics at 60 Hz "
           "1.7x Phase I + II; benchmarks/results/certified_gap.md); global = also branch-and-bound until the gap is <= "
           "--certify-gap or --certify-time-limit; none = no certificate. Blocks with excitation, EMG, metabolic "
           "or tendon-force-rate terms or compliant tendons as states get none (not_covered), with the reason, "
           "at no cost", commands=("run", "demo", "random-starts"), in_manifest=False),
    Option("certify_gap", "settings", Interval(0, 1, closed="neither"), 1e-3,
           "the certificate's target relative gap: a block is certified when (objective − bound)/objective is "
           "at most this; bound tightens past the Lagrangian bound, and global searches, only until it is",
           commands=("run", "demo", "random-starts"), in_manifest=False),
    Option("certify_time_limit_s", "settings", Interval(0, 7 * 24 * 3600.0, closed="neither"), 600.0,
           "wall-time limit of --certify global per block (its chain dual and branch-and-bound stop there with "
           "the bound found so far, still valid)", unit="s", flag="--certify-time-limit",
           commands=("run", "demo", "random-starts"), in_manifest=False),
    Option("seed", "settings", Interval(0, 2**32 - 1, integer=True), 0,
           "seed of the identification experiment's signals", commands=SOLVE + ("identify",)),
    Option("parallel", "settings", Parallel(), "auto",
           "solve blocks in parallel processes: true, false or auto (when two or more blocks are large)",
           commands=SOLVE, in_manifest=False),
    Option("ipopt_options", "settings", KeyValues(_ipopt_value), {},
           "extra IPOPT options for Phase II, e.g. tol=1e-6 (checked when Phase II is built)",
           flag="--ipopt-option", commands=SOLVE, repeatable=True),
    Option("time_limit_s", "limit", OrNone(Interval(0, 7 * 24 * 3600.0, closed="right")), None,
           "wall-time limit per solver phase and block (batch: each phase gets S, the whole trial is stopped at "
           "1.1·S + 15 s; random-starts: per Phase II solve, default 60 s); none = no limit", unit="s",
           flag="--time-limit", manifest_aliases=("time_limit",), commands=SOLVE + ("batch",), nullable=True,
           command_defaults={"demo": DEFAULT_TIME_LIMIT_S, "run": DEFAULT_TIME_LIMIT_S,
                             "batch": DEFAULT_TIME_LIMIT_S, "random-starts": 60.0}),
    # --- transforms
    Option("t0", "transform", Interval(), None, "start of the time window", unit="s",
           commands=SOLVE + ("import",), nullable=True),
    Option("t1", "transform", Interval(), None,
           "end of the time window: the grid ends at t1 exactly (when t1 - t0 is not a whole number of sample "
           "periods, in equal steps slightly shorter than 1/sample_rate, the fewest that end there, as Moco sizes "
           "a mesh; printed and recorded as provenance time_grid)", unit="s",
           commands=SOLVE + ("import",), nullable=True),
    Option("sample_rate", "transform", Interval(*SAMPLE_RATE_RANGE_HZ, unit="Hz"), None,
           "sample rate of the solve grid: OpenSim inputs are imported at it (default 100 Hz), a problem file is "
           "resampled to it (default: its own rate); identify: the rate to identify at", unit="Hz",
           aliases=("--import-rate", "--fs"), manifest_aliases=("import_rate",),
           commands=SOLVE + ("import", "identify"), nullable=True),
    Option("cycle", "transform", Choice(("right", "left")), None,
           "solve one gait cycle of that foot: heel strike to the next heel strike, at the 20 N upward crossings of "
           "its vertical GRF (OpenSim inputs: from the external loads; when the kinematics hold no full cycle, the "
           "part of the GRF's cycle they cover most, with a warning, and the report's axis says it: '% of the right "
           "gait cycle (80 % covered)'; a problem file: from its own GRF); within t0..t1 "
           "if given; none = the whole time window", commands=("run", "import"), nullable=True),
    # --- OpenSim import
    Option("lowpass", "import", Interval(0, math.inf, closed="neither", unit="Hz"), None,
           "low-pass the kinematics before inverse dynamics (OpenSim users often use 6 Hz); none = unfiltered",
           unit="Hz", commands=("run", "import"), nullable=True),
    Option("model_processing", "import", Choice(MODEL_PROCESSING), "mocoinverse",
           "mocoinverse: rigid tendons, DeGrooteFregly muscles, residuals and 1 N·m reserves as OpenSim's "
           "exampleMocoInverse; none: the model as it is", commands=("run", "import")),
    Option("active_force_width_scale", "import", Interval(0, 10, closed="right"), 1.0,
           "width factor of the active force-length curve with model_processing mocoinverse: 1 = the published "
           "curve (in-vivo knee loads on GC5: physinv validate knee-loads); 1.5 as exampleMocoInverse",
           flag="--active-force-width", commands=("run", "import")),
    Option("excitation_floor", "import", ExcitationFloor(), "auto",
           "lower bound of muscle excitations: auto = OpenSim's min_control, but 0 for a Millard/Thelen muscle "
           "converted to DeGrooteFregly whose file does not set it (its 0.01 is the class's minimum_activation, "
           "dropped with it; GC5 knee loads); model = OpenSim's min_control always (as MocoInverse); a number "
           "in [0, 1) = that bound for every muscle", commands=("run", "import")),
    Option("ground_forces", "import", Choice(GROUND_FORCES), "keep",
           "external forces applied to ground act on no body: keep (warned) or assign each to the foot nearest "
           "its centre of pressure (reported)", commands=("run", "import")),
    Option("emg_map", "import", KeyValues(_muscle_list, "CHANNEL=MUSCLE[,MUSCLE]", metavar="CHANNEL=MUSCLE[,MUSCLE]"),
           {}, "map an EMG channel to muscles (CHANNEL= ignores it); default: by name (CHANNEL, CHANNEL_r, CHANNEL_l); "
           "on a problem file it changes the file's map", commands=EMG_MAP, repeatable=True),
    Option("emg_side", "import", Choice(("left", "right", "both", "r", "l")), None,
           "keep one leg's mapped muscles (r, l: the same); both: keep both legs without the warning for channels mapped to both",
           commands=EMG_MAP, nullable=True),
    Option("emg_process", "import", Flag(), False,
           "the EMG file is raw: band-pass, rectify, low-pass and normalize it before import (tracking raw EMG is "
           "refused)", commands=("run", "import")),
    Option("emg_bandpass", "import", Pair(Interval(0, math.inf, closed="neither", unit="Hz"), ("LO", "HI")),
           (20.0, 450.0), "emg_process band-pass edges (HI below the Nyquist frequency)", unit="Hz",
           commands=("run", "import")),
    Option("emg_lowpass", "import", Interval(0, math.inf, closed="neither", unit="Hz"), 6.0,
           "emg_process envelope low-pass cut-off", unit="Hz", commands=("run", "import")),
    Option("emg_mvc", "import", KeyValues(_positive, "CHANNEL=VALUE", metavar="CHANNEL=VALUE"), {},
           "emg_process: normalize each channel by its MVC envelope peak (raw EMG units; every channel); default: "
           "the trial's maximum", commands=("run", "import"), repeatable=True),
    Option("coordinate_actuators", "import", CoordinateActuators(), (), "add a CoordinateActuator (e.g. lumbar_extension:100:-1:1 for a model without lumbar muscles)",
           flag="--coordinate-actuator", commands=("run", "import"), repeatable=True),
    Option("muscle_paths", "import", Choice(MUSCLE_PATHS), "auto",
           "auto: with model_processing mocoinverse, the FunctionBasedPathSet given, else the one shipped beside the "
           "model as <model>_FunctionBasedPathSet.xml (as exampleMocoInverse; its fit error is reported), else the "
           "geometric paths; geometric: the model's own paths even when a set ships",
           commands=("run", "import")),
    Option("path_tables", "import", Interval(0, 45, closed="right", unit="deg"), None,
           "muscle lengths and moment arms from look-up tables of the model's paths at this step (degrees; e.g. 5 "
           "or 10), linearly interpolated, instead of the paths evaluated at every frame (the muscle-model "
           "ladder's table variant, physinv.io.opensim.path_tables; a step whose tables OpenSim would need more than "
           "100 000 pose-coordinates to fill is refused at once, naming a step that fits); none = the paths themselves",
           unit="deg",
           commands=("run", "import"), nullable=True),
    Option("assembly", "import", Choice(ASSEMBLY_MODES), "auto",
           "coupled coordinates: auto = from the coupler functions when the model's only constraints are "
           "couplers (exact), else OpenSim's assembler; opensim = always the assembler, as MocoInverse "
           "(bit-identical to it, ~10 ms a kinematics row; its 2e-9 rad tolerance moves tau_id by up to ~0.1 N)",
           commands=("run", "import")),
    Option("import_cache", "import", Flag(), True,
           "use the per-model import cache ($PHYSINV_CACHE, default ~/.cache/physinv; see `physinv cache`)",
           commands=("run", "import")),
    Option("actuator_file", "import", Text(), None,
           "add the CoordinateActuators of an OpenSim actuator set (.xml ForceSet, e.g. a CMC actuator file); its "
           "point/torque actuators (CMC's pelvis residuals) and those on welded or residual dofs are skipped, named "
           "in a warning; none = no file", flag="--actuators", commands=("run", "import"), nullable=True),
    Option("residuals", "import", Residuals(), None,
           "strength of the residual actuators on the root (pelvis) joint's coordinates; none = MocoInverse's 50 N "
           "on translations and 250 N·m on rotations (50:250)", commands=("run", "import"), nullable=True),
)
OPTIONS: dict[str, Option] = {o.name: o for o in _OPTIONS}
MANIFEST_KEYS: dict[str, Option] = {**{o.name: o for o in _OPTIONS if o.in_manifest},
                                    **{a: o for o in _OPTIONS if o.in_manifest for a in o.manifest_aliases}}


def field_default(name: str) -> Any:
    """A dataclass field of option ``name`` with the table's default (a fresh dict per instance)."""
    d = OPTIONS[name].default
    return field(default_factory=lambda: dict(d)) if isinstance(d, dict) else field(default=d)


def check_fields(instance: Any, where: str) -> None:
    """Parse every field of the frozen dataclass ``instance`` that is an option by its row (text
    normalized; an error names ``where.field``). The objective rows are not fields: they build an
    `~physinv.objective.Objective` (`physinv.settings.objective_from_options`)."""
    for f in dataclasses.fields(instance):
        o = OPTIONS.get(f.name)
        if o is not None and o.kind != "objective":
            object.__setattr__(instance, f.name, o.parse(getattr(instance, f.name), f"{where}.{f.name}"))


def replace_fields(instance: Any, changes: Mapping[str, Any], what: str) -> Any:
    """``dataclasses.replace(instance, **changes)``; an unknown name is an error that says it is no
    ``what`` (e.g. "settings"), suggests the closest field and lists them all."""
    known = [f.name for f in dataclasses.fields(instance)]
    unknown = [k for k in changes if k not in known]
    if unknown:
        import difflib

        close = {k: difflib.get_close_matches(k, known, n=1, cutoff=0.5) for k in unknown}
        said = ", ".join(f"{k!r}" + (f" (did you mean {c[0]!r}?)" if c else "") for k, c in close.items())
        raise PhysinvInputError(f"unknown {what} {said}; known: {', '.join(known)}")
    return dataclasses.replace(instance, **changes)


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
        if isinstance(o.constraint, Flag):  # a bare flag switches it on (--precise); "--precise false" works too
            kw["nargs"], kw["const"] = "?", "true"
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


def attributes_docstring(names: Iterable[str]) -> str:
    """An attribute list (help, unit, values, default) of the options ``names``, from the table."""
    rows = []
    for name in names:
        o = OPTIONS[name]
        unit = f" ({o.unit})" if o.unit else ""
        rows.append(f"    {o.name}: {o.help}{unit}; {o.constraint.describe()}; default {o.default_text()}.")
    return "\n".join(rows)


def settings_docstring() -> str:
    """The attribute list of the ``Settings`` docstring, generated from the table."""
    objective = ("    objective: cost terms and weights (an Objective; CLI/manifest: objective, actuator_weight, "
                 "emg_weight, metabolic_weight, metabolic_model); default Σa² + Σ actuator control² (the objective "
                 "option's default, chosen by the knee-load validation, docs/knee_loads.md).")
    return objective + "\n" + attributes_docstring(o.name for o in _OPTIONS if o.kind in ("settings", "limit"))
