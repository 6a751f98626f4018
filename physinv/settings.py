"""Solve settings, declared once with their allowed values (one error type for bad ones)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Mapping

from physinv.emg_tracking import EmgTracking
from physinv.io.emg_scales import apply_calibration, load_calibration
from physinv.muscle_model import check_settings as check_muscle_model
from physinv.errors import PhysinvInputError
from physinv.objective import Objective
from physinv.options import OPTIONS, check_fields, field_default as _default, replace_fields, settings_docstring, \
    with_defaults
from physinv.physiology.activation import ACTIVATION_MODELS, ACTIVATIONS
from physinv.status import Phase
from physinv.terms import TERMS


@dataclass(frozen=True)
class Settings:
    #: the `objective` option's default preset (Σa², docs/knee_loads.md)
    objective: Objective = field(default_factory=lambda: Objective.preset(OPTIONS["objective"].default))
    activation: str = _default("activation")
    smoothing: float = _default("smoothing")
    time_constants: tuple[float, float] | None = _default("time_constants")
    scheme: str = _default("scheme")
    initial: str = _default("initial")
    identification_order: int = _default("identification_order")
    phases: tuple[str, ...] = _default("phases")
    reserves: float | None = _default("reserves")
    time_limit_s: float | None = _default("time_limit_s")
    parallel: bool | str = _default("parallel")
    ipopt_options: dict[str, Any] = _default("ipopt_options")
    seed: int = _default("seed")
    contraction: str = _default("contraction")
    curves: str = _default("curves")
    precise: bool = _default("precise")
    tendon_compliance: str | tuple[str, ...] | None = _default("tendon_compliance")
    muscle_model: str | None = _default("muscle_model")
    synergies: int | None = _default("synergies")
    certify: str = _default("certify")
    certify_gap: float = _default("certify_gap")
    certify_time_limit_s: float = _default("certify_time_limit_s")

    def __post_init__(self) -> None:
        check_fields(self, "Settings")  # each field checked (and text normalized) by its row of the options table
        if not isinstance(self.objective, Objective):
            raise PhysinvInputError(f"Settings.objective: expected an Objective, got {self.objective!r}")
        if self.scheme == "exact_zoh" and self.activation == "degroote_fregly":
            raise PhysinvInputError("scheme 'exact_zoh' has no closed form for the DeGrooteFregly model; use "
                                    "'backward_euler' or 'midpoint'")
        check_muscle_model(self.muscle_model, self.tendon_compliance, activation=self.activation, curves=self.curves)
        object.__setattr__(self, "phases", tuple(Phase(p) for p in self.phases))
        if ACTIVATION_MODELS[self.activation].output_map and Phase.MSO in self.phases:
            raise PhysinvInputError(
                f"activation {self.activation!r}: its activation is a static map of a calcium state, which the mso "
                "phase (frame by frame on the activation) does not carry; run phase1/phase2/classical, or mso with "
                "he, degroote_fregly, linear or h2")
        if Phase.PHASE2 in self.phases and Phase.PHASE1 not in self.phases:
            raise PhysinvInputError("phase2 is hot-started by phase1: include 'phase1' in phases")

    def replace(self, **changes: Any) -> "Settings":
        return replace_fields(self, changes, "settings")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["objective"] = self.objective.to_dict()
        d["phases"] = [p.value for p in self.phases]
        return d


def activation_model(kind: str, tau_act: Any = None, tau_deact: Any = None, smoothing: float = 0.1) -> Any:
    """The activation dynamics ``kind`` with per-muscle time constants (s); None = the model's defaults.

    The linear model has a single time constant: the activation one.
    """
    cls = ACTIVATION_MODELS.get(kind)
    if cls is None:
        raise PhysinvInputError(f"activation: expected one of {', '.join(ACTIVATIONS)}, got {kind!r}")
    return cls.with_time_constants(tau_act, tau_deact, smoothing=smoothing)


Settings.__doc__ = """How to solve a problem (every field is a row of :mod:`physinv.options`).

Attributes:
""" + settings_docstring()


def emg_tracking_from_options(values: Mapping[str, Any]) -> EmgTracking:
    """The :class:`EmgTracking` of parsed ``emg_*`` options (rows of :mod:`physinv.options`); missing
    ones take the dataclass defaults. ``emg_scales`` (a calibration file) fixes scales and delays."""
    get = lambda k, d: d if values.get(k) is None else values[k]  # noqa: E731
    d = EmgTracking()
    opt = EmgTracking(mode=get("emg_mode", d.mode), track=values.get("emg_track") or None,
                      scale_bounds=tuple(get("emg_scale_bounds", d.scale_bounds)),
                      scale_groups=tuple((k, tuple(v)) for k, v in (values.get("emg_scale_groups") or {}).items()),
                      delays=tuple((values.get("emg_delays") or {}).items()), band=get("emg_band", d.band),
                      per_duration=bool(get("emg_per_duration", d.per_duration)),
                      reference=bool(get("emg_reference", d.reference)))
    if values.get("emg_scales"):
        opt = apply_calibration(opt, load_calibration(values["emg_scales"]))
    return opt


def objective_from_options(values: Mapping[str, Any]) -> Objective:
    """The :class:`~physinv.objective.Objective` of the objective options (preset, then weights)."""
    obj = Objective.preset(values.get("objective") or OPTIONS["objective"].default)
    changes: dict[str, Any] = {}
    for term in TERMS.values():  # each term's weight option (Term.option); its default leaves the preset's weight
        v = values.get(term.option) if term.option else None
        if v is not None and v != OPTIONS[term.option].default:
            changes.update(term.weight_changes(v))
    changes["emg"] = emg_tracking_from_options(values)
    if values.get("metabolic_model"):
        changes["metabolic_model"] = values["metabolic_model"]
    return replace(obj, **changes)


def settings_from_options(values: Mapping[str, Any], *, command: str | None = None, where: str = "options") -> "Settings":
    """``Settings`` from parsed option values (missing ones take the table's defaults)."""
    complete = with_defaults(values, command)
    kw = {o.name: complete[o.name] for o in OPTIONS.values() if o.kind in ("settings", "limit")}
    try:
        return Settings(objective=objective_from_options(complete), **kw)
    except PhysinvInputError as exc:
        raise PhysinvInputError(f"{where}: {exc}") from None
