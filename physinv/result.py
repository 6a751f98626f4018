"""The result of a solve: labelled arrays, per-block statuses and timings, residuals, diagnostics.

Arrays are [K, J] over (time, muscle) or [K, A] over (time, actuator), named with the problem's
OpenSim names. Failures are values here (``status`` per phase and block), never exceptions.
"""
from __future__ import annotations

import html
import json
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from physinv.status import FINAL_ORDER, Phase, PhaseReport, Status, worst

BOUND_TOL = 1e-4
"""An activation/excitation within this of a bound counts as 'at the bound'."""


@dataclass
class BlockResult:
    """One independent block: what ran, how it went, and the worst residuals."""

    label: str
    muscles: list[str]
    dofs: list[str]
    actuators: list[str]
    samples: int
    phases: dict[str, PhaseReport]
    objective: float
    objective_terms: dict[str, float]
    identified_model: dict[str, Any] | None
    max_reserve: float  # N·m (or N), max |reserve generalized force|
    max_equilibrium_residual: float  # N·m (or N)
    max_dynamics_residual: float  # activation units (discretized dynamics residual)
    max_bound_violation: float
    muscles_at_upper_bound: list[str]
    contraction_r2_min: float
    infeasible: dict[str, list[float]] = field(default_factory=dict)
    emg_scales: dict[str, float] = field(default_factory=dict)  # fitted (or fixed) EMG scale factors
    solution: str = ""  # the Phase whose solution is written: phase2, phase1, classical, mso, or elastic (infeasible)
    #: ``--certify``: ``physinv.certify.Certificate.to_dict()`` of the Phase II solution (status, lower_bound,
    #: certified_gap, method, message, bound_s, ...); empty without a certificate
    certificate: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> Status:
        """The status of the phase whose solution is the answer (``FINAL_ORDER``: Phase II if it ran)."""
        for phase in FINAL_ORDER:
            if phase in self.phases:
                return self.phases[phase].status
        return Status.SKIPPED

    @property
    def success(self) -> bool:
        return self.status.success

    @property
    def converged(self) -> bool:
        """Whether the written solution is a converged one (its phase succeeded; the elastic one for
        an infeasible block), not a solver's last iterate at a time or iteration limit."""
        rep = self.phases.get(self.solution)
        return rep.status.success if rep is not None else self.success

    def summary(self) -> dict[str, Any]:
        """The per-block row of the run summary (JSON-ready); no reserve figure from an unconverged solution."""
        p1, p2, cl = (self.phases.get(p) for p in (Phase.PHASE1, Phase.PHASE2, Phase.CLASSICAL))
        return {
            "block": self.label,
            "muscles": len(self.muscles),
            "dofs": len(self.dofs),
            "samples": self.samples,
            "status": self.status,
            "phase1_status": p1.status if p1 else None,
            "phase2_status": p2.status if p2 else None,
            "phase1_s": round(p1.wall_s + p1.build_s, 4) if p1 else None,
            "phase2_s": round(p2.wall_s + p2.build_s, 4) if p2 else None,
            "phase1_iterations": p1.iterations if p1 else None,
            "phase2_iterations": p2.iterations if p2 else None,
            "classical_status": cl.status if cl else None,
            "classical_s": round(cl.wall_s + cl.build_s, 4) if cl else None,
            **({"mso_status": ms.status, "mso_s": round(ms.wall_s + ms.build_s, 4),
                "mso_infeasible_frames_s": ms.details.get("infeasible_frames_s", [])}
               if (ms := self.phases.get(Phase.MSO)) else {}),
            "objective": _num(self.objective),
            "max_reserve": _num(self.max_reserve) if self.converged else None,
            "worst_residual": _num(max(self.max_equilibrium_residual, self.max_dynamics_residual)),
            "max_equilibrium_residual_Nm": _num(self.max_equilibrium_residual),
            "max_dynamics_residual": _num(self.max_dynamics_residual),
            "muscles_at_upper_bound": self.muscles_at_upper_bound,
            "infeasible": self.infeasible,
            **({"emg_scales": self.emg_scales} if self.emg_scales else {}),
            "solution": self.solution,
            **({"lower_bound": _num(self.certificate.get("lower_bound")),
                "certified_gap": _num(self.certificate.get("certified_gap")),
                "certificate": self.certificate} if self.certificate else {}),
        }

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["status"] = self.status
        return d


def _num(x: float | None) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def certificate_line(label: str, cert: dict[str, Any]) -> str:
    """One console line of a block's certificate (``BlockResult.certificate``)."""
    status = cert.get("status", "")
    if status in ("certified", "bounded"):
        return (f"certificate {label}: lower bound {cert['lower_bound']:.8g} ({cert.get('method', '')}) <= global optimum "
                f"<= objective {cert['phase2_objective']:.8g}: certified gap {cert['certified_gap']:.2e}, {status} "
                f"({cert.get('bound_s', 0.0):.2f} s)"
                + (f"; the global search found this better point (the hot start ended at "
                   f"{cert['hot_start_objective']:.8g}, gap {cert['hot_start_certified_gap']:.2e})"
                   if cert.get("written") == "better point" else
                   f"; the global search found a better point, objective {cert['upper_bound']:.8g} (not the one written)"
                   if cert.get("upper_bound") is not None and cert["upper_bound"] < cert["phase2_objective"] else "")
                + ("; --certify global tightens it (relaxation, chain dual, branch-and-bound within --certify-time-limit)"
                   if status == "bounded" and cert.get("mode") == "bound" else ""))
    return f"certificate {label}: none ({status}) — {cert.get('message', '')}"


@dataclass
class Result:
    """Excitations, activations and forces of a whole problem (blocks merged)."""

    name: str
    time: np.ndarray
    muscle_names: list[str]
    dof_names: list[str]
    actuator_names: list[str]
    actuator_dofs: list[str]
    excitation: np.ndarray  # [K, J]
    activation: np.ndarray  # [K, J]
    force: np.ndarray  # [K, J] N
    actuator_control: np.ndarray  # [K, A]
    actuator_force: np.ndarray  # [K, A] N·m or N
    equilibrium_residual: np.ndarray  # [K, N] N·m or N
    joint_moments: np.ndarray  # [K, N] the moments that were to be met
    muscle_moments: np.ndarray  # [K, N] Σ R F
    blocks: list[BlockResult]
    settings: dict[str, Any]
    objective: float
    objective_terms: dict[str, float]
    phase1: dict[str, np.ndarray] = field(default_factory=dict)  # excitation/activation/force of Phase I
    classical: dict[str, np.ndarray] = field(default_factory=dict)  # activation/force of the classical inverse
    mso: dict[str, np.ndarray] = field(default_factory=dict)  # excitation/activation/force/actuator_control of MSO
    metabolics: dict[str, Any] = field(default_factory=dict)  # per solution: energy J, W, W/kg, bound violations
    metabolic_power: dict[str, np.ndarray] = field(default_factory=dict)  # final solution: group/"total" -> [K] W
    actuator_only: dict[str, Any] = field(default_factory=dict)
    identification: list[dict[str, Any]] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    versions: dict[str, str] = field(default_factory=dict)
    emg: dict[str, Any] | None = None  # {"channels": [...], "data": [K, C], "muscle_map": {channel: [muscles]}}
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # problem time series, e.g. grf_vertical [K, 2] N
    provenance: dict[str, Any] = field(default_factory=dict)  # the problem's (files, body_mass_kg, ...)
    mean_moment_arms: np.ndarray | None = None  # [J, N] m, each muscle's moment arm on each dof, time mean
    emg_tracking: dict[str, Any] = field(default_factory=dict)  # EMG-informed runs: scales, agreement, cost
    #: compliant tendons: the tendon_compliance choice (``physinv.tendon_compliance.ComplianceChoice``) and
    #: per compliant muscle the operating ranges of its fiber and tendon (``tendon_states``)
    tendons: dict[str, Any] = field(default_factory=dict)
    #: the final solution's compliant tendons, OpenSim's output names -> [K, Jc] (columns:
    #: ``tendons["compliant_muscles"]``): normalized_tendon_force, normalized_fiber_length,
    #: normalized_fiber_velocity, tendon_strain, normalized_tendon_force_rate (1/s)
    tendon_states: dict[str, np.ndarray] = field(default_factory=dict)
    #: per dof "rotational" or "translational" (the problem's; empty for runs written before it was kept)
    dof_types: list[str] = field(default_factory=list)

    # ---------------------------------------------------------------- status
    @property
    def status(self) -> Status:
        """'optimal' if every block is optimal; else the most severe block status."""
        statuses = [b.status for b in self.blocks]
        if self.actuator_only.get("infeasible"):
            statuses.append(Status.INFEASIBLE)
        return worst(statuses)

    @property
    def success(self) -> bool:
        return self.status.success

    @property
    def not_converged(self) -> list[str]:
        """Labels of the blocks whose written solution did not converge (`BlockResult.converged`)."""
        return [b.label for b in self.blocks if not b.converged]

    def muscle_index(self, name: str) -> int:
        try:
            return self.muscle_names.index(name)
        except ValueError:
            raise KeyError(f"unknown muscle {name!r}") from None

    # ---------------------------------------------------------------- summaries
    def summary(self) -> dict[str, Any]:
        """The run summary (also written as summary.json): settings, versions, blocks, totals."""
        return {
            "name": self.name,
            "status": self.status,
            "objective": _num(self.objective),
            "objective_terms": {k: _num(v) for k, v in self.objective_terms.items()},
            "samples": int(self.time.size),
            "time_range_s": [float(self.time[0]), float(self.time[-1])],
            "muscles": len(self.muscle_names),
            "dofs": len(self.dof_names),
            "dof_types": dict(zip(self.dof_names, self.dof_types)),
            "converged": not self.not_converged,
            "not_converged": self.not_converged,
            "blocks": [b.summary() for b in self.blocks],
            "actuator_only_dofs": {
                "dofs": self.actuator_only.get("dofs", []),
                "infeasible": self.actuator_only.get("infeasible", {}),
                "objective": _num(self.actuator_only.get("objective", float("nan"))),
            },
            "max_equilibrium_residual_Nm": _num(float(np.max(np.abs(self.equilibrium_residual)))),
            "metabolics": self.metabolics,
            "timings_s": {k: round(v, 4) for k, v in self.timings.items()},
            "settings": self.settings,
            "versions": self.versions,
            **({"emg_tracking": self.emg_tracking} if self.emg_tracking else {}),
            **({"tendons": self.tendons} if self.tendons else {}),
        }

    def table(self) -> str:
        """A plain-text table: per block muscles, samples, Phase I/II time, iterations, objective,
        max reserve, worst residual."""
        head = f"{'block':<10}{'muscles':>8}{'samples':>8}{'status':>12}{'PhI s':>8}{'PhII s':>8}{'iter':>6}" \
               f"{'objective':>12}{'max res.':>10}{'residual':>10}"
        lines = [head, "-" * len(head)]
        for b in self.blocks:
            s = b.summary()
            f = lambda v, fmt: "-" if v is None else format(v, fmt)  # noqa: E731
            lines.append(
                f"{b.label:<10}{s['muscles']:>8}{s['samples']:>8}{s['status']:>12}{f(s['phase1_s'], '.3f'):>8}"
                f"{f(s['phase2_s'], '.3f'):>8}{f(s['phase2_iterations'] or s['phase1_iterations'], 'd'):>6}"
                f"{f(s['objective'], '.5g'):>12}{f(s['max_reserve'], '.3g'):>10}{f(s['worst_residual'], '.1e'):>10}"
            )
        lines += [certificate_line(b.label, b.certificate) for b in self.blocks if b.certificate]
        if self.not_converged:  # no total of the converged parts: it would read as the run's
            lines.append(f"total objective - (not converged: {', '.join(self.not_converged)}); status {self.status}")
        else:
            lines.append(f"total objective {self.objective:.6g} "
                         f"({', '.join(f'{k} {v:.4g}' for k, v in self.objective_terms.items())}); status {self.status}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<physinv.Result {self.name!r}: {len(self.blocks)} blocks, status {self.status}, objective {self.objective:.6g}>"

    def _repr_html_(self) -> str:
        rows = "".join(
            "<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in (
                s["block"], s["muscles"], s["samples"], s["status"], s["phase1_s"], s["phase2_s"],
                s["phase2_iterations"], f"{s['objective']:.5g}" if s["objective"] is not None else "-",
                f"{s['max_reserve']:.3g}" if s["max_reserve"] is not None else "-",
                f"{s['worst_residual']:.1e}" if s["worst_residual"] is not None else "-")) + "</tr>"
            for s in (b.summary() for b in self.blocks))
        return (f"<div><b>physinv result</b> {html.escape(self.name)} — status <b>{self.status}</b>, objective "
                f"{self.objective:.6g}, {self.time.size} samples, {len(self.muscle_names)} muscles"
                "<table><tr><th>block</th><th>muscles</th><th>samples</th><th>status</th><th>Phase I s</th>"
                "<th>Phase II s</th><th>iterations</th><th>objective</th><th>max reserve</th><th>worst residual</th></tr>"
                f"{rows}</table></div>")

    # ---------------------------------------------------------------- conversions
    def to_dataframe(self, quantity: str = "activation"):
        """pandas DataFrame [time × muscle] of excitation, activation or force (or actuator_control)."""
        import pandas as pd

        arr = getattr(self, quantity)
        cols = self.actuator_names if quantity.startswith("actuator") else self.muscle_names
        return pd.DataFrame(arr, index=pd.Index(self.time, name="time"), columns=cols)

    def to_xarray(self):
        """xarray Dataset with dims (time, muscle), (time, actuator), (time, dof)."""
        import xarray as xr

        ds = xr.Dataset(
            {
                "excitation": (("time", "muscle"), self.excitation, {"units": "1"}),
                "activation": (("time", "muscle"), self.activation, {"units": "1"}),
                "force": (("time", "muscle"), self.force, {"units": "N"}),
                "actuator_control": (("time", "actuator"), self.actuator_control, {"units": "1"}),
                "actuator_force": (("time", "actuator"), self.actuator_force, {"units": "N·m | N"}),
                "joint_moment": (("time", "dof"), self.joint_moments, {"units": "N·m | N"}),
                "muscle_moment": (("time", "dof"), self.muscle_moments, {"units": "N·m | N"}),
                "equilibrium_residual": (("time", "dof"), self.equilibrium_residual, {"units": "N·m | N"}),
            },
            coords={"time": ("time", self.time, {"units": "s"}), "muscle": self.muscle_names,
                    "actuator": self.actuator_names, "dof": self.dof_names},
            attrs={"name": self.name, "status": self.status, "objective": self.objective,
                   "settings": json.dumps(self.settings)},
        )
        return ds
