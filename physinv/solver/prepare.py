"""One preparation step for every consumer of the programs: ``solve``, random starts, batches.

:func:`prepare` applies the ``tendon_compliance`` setting (``physinv.tendon_compliance``), checks the
settings against the problem (every musculotendon representable with its tendon model, EMG tracking
needs mapped EMG, IPOPT options are valid), adds the requested reserves, splits the problem into blocks and solves the
actuator-only dofs in closed form. Each :class:`PreparedBlock` then builds, on demand and once, its
transcription, contraction linearization, exact activation model, identified linear models and the
Phase I / Phase II programs, all from the same settings, so no consumer can drop one of them.
A prepared block holds only a problem and settings until used, so it pickles to worker processes.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from physinv.emg_tracking import coupled_muscles
from physinv.errors import PhysinvDataWarning, PhysinvInputError
from physinv.muscle_model import activation_dynamics, apply_muscle_model, ideal_force
from physinv.objective import check_emg_tracking
from physinv.problem import Problem
from physinv.physiology.activation import ACTIVATION_MODELS
from physinv.settings import Settings, activation_model
from physinv.solver.blocks import ActuatorOnlyDofs, Block, crossing_matrix, decompose
from physinv.status import Phase
from physinv.tendon_compliance import apply_tendon_compliance


@dataclass
class PreparedBlock:
    """One independent block of a prepared problem (see module docstring)."""

    block: Block
    settings: Settings
    synergy_weights: np.ndarray | None = None  #: [J, G] W of a = W·s (``Settings.synergies``; None: none yet)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def whole(cls, problem: Problem, settings: Settings, label: str = "all") -> "PreparedBlock":
        """``problem`` as one block, not split (benchmarks and tests of a single program)."""
        J, N, A = problem.n_muscles, problem.n_dofs, len(problem.actuators)
        return cls(Block(label, problem, np.arange(J), np.arange(N), np.arange(A)), settings)

    @property
    def label(self) -> str:
        return self.block.label

    @property
    def problem(self) -> Problem:
        return self.block.problem

    def __getstate__(self) -> dict[str, Any]:  # built programs hold solver objects: rebuild them
        return {"block": self.block, "settings": self.settings, "synergy_weights": self.synergy_weights, "_cache": {}}

    def _built(self, key: str, build: Any) -> Any:
        if key not in self._cache:
            with self.problem.naming():  # errors of the physiology's array functions name the block's muscles
                self._cache[key] = build()
        return self._cache[key]

    @property
    def dynamics(self) -> bool:
        """Whether activations follow excitations through activation dynamics (``muscle_model``; False: a = u)."""
        return activation_dynamics(self.settings.muscle_model)

    @property
    def contraction(self) -> Any:
        """The global line fit F = v + w·a of every muscle (``ContractionLinearization``); the ideal force
        generator F = F0·a of ``muscle_model`` np and mtg (``physinv.muscle_model.ideal_force``)."""
        from physinv.solver.linearize import ideal_force_contraction, linearize_contraction

        if ideal_force(self.settings.muscle_model):
            return self._built("contraction", lambda: ideal_force_contraction(self.problem))
        return self._built("contraction", lambda: linearize_contraction(self.problem, curves=self.settings.curves))

    @property
    def tendon_columns(self) -> np.ndarray:
        """The block's muscles whose tendon force is a state of Phase I and II: the compliant ones,
        unless the contraction is ``affine`` (``Settings.contraction``)."""
        if self.settings.contraction == "affine":
            return np.zeros(0, int)
        return np.flatnonzero(~np.asarray(self.problem.muscles.ignore_tendon_compliance, bool))

    @property
    def transcription(self) -> Any:
        from physinv.solver.transcription import transcribe

        return self._built("transcription", lambda: transcribe(self.problem, self.contraction.model,
                                                               self.settings.objective, self.tendon_columns,
                                                               synergies=self.synergy_weights,
                                                               curves=self.settings.curves))

    @property
    def tendon(self) -> Any:
        """Phase I's identified tendon dynamics of the ``tendon_columns`` (``TendonIdentification``),
        None without any."""
        from physinv.solver.linearize import identify_tendon

        def build() -> Any:
            cols = self.tendon_columns
            if not cols.size:
                return None
            s = self.settings
            ta, td = self.time_constants()
            model = activation_model(s.activation, ta[cols], td[cols], s.smoothing)
            return identify_tendon(self.problem, cols, self.contraction.model, model, s.scheme, seed=s.seed,
                                   curves=s.curves)
        return self._built("tendon", build)

    def time_constants(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-muscle (τ_act, τ_deact) in s: the settings' if given, else the problem's; for the calcium
        models (Audu, Hatze: an output map) their own calcium rate's 1/rate, not the problem's
        activation time constants, which describe another model."""
        from physinv.physiology.activation import ACTIVATION_MODELS

        s, p = self.settings, self.problem
        if s.time_constants is not None:
            return np.full(p.n_muscles, s.time_constants[0]), np.full(p.n_muscles, s.time_constants[1])
        if ACTIVATION_MODELS[s.activation].output_map:
            tau = 1.0 / float(ACTIVATION_MODELS[s.activation]().calcium_rate)
            return np.full(p.n_muscles, tau), np.full(p.n_muscles, tau)
        return np.asarray(p.activation_time_constant), np.asarray(p.deactivation_time_constant)

    @property
    def activation(self) -> Any:
        """The exact activation dynamics of Phase II."""
        return self._built("activation", lambda: activation_model(self.settings.activation, *self.time_constants(),
                                                                  self.settings.smoothing))

    def identified(self) -> tuple[list[Any] | None, list[Any], float]:
        """(per-muscle identified linear models, the identification runs, wall time s); (None, [], 0)
        without activation dynamics (``dynamics``)."""
        from physinv.solver.linearize import identify_for_muscles

        def build() -> tuple[list[Any] | None, list[Any], float]:
            s = self.settings
            if not self.dynamics:
                return None, [], 0.0
            t0 = time.perf_counter()
            models, runs = identify_for_muscles(s.activation, *self.time_constants(), s.smoothing,
                                                self.problem.sample_rate, s.scheme, s.identification_order, s.seed)
            return models, runs, time.perf_counter() - t0
        return self._built("identified", build)

    def phase1(self, *, elastic: float | None = None) -> Any:
        """The Phase I program (``elastic``: weight of the equilibrium slack, None = strict); long
        blocks get overlapping windows (``physinv.solver.windows``)."""
        from physinv.solver.windows import phase1_program

        s = self.settings
        # Clarabel's loose default tolerance is measured only for the effort costs: a metabolic Phase II
        # (nonconvex) from the loose hot start took a few more IPOPT iterations in total (the embedded
        # demo trial, right/left leg, umberger 107/46, umberger2003 136/91, bhargava 51/47 against
        # 82/48, 105/67, 49/46 from the tight one), so that hot start stays tight.
        precise = s.precise or s.objective.metabolic > 0
        # The strict program's solution only hot-starts Phase II when Phase II follows (the elastic one
        # can become the result): the looser hot-start tolerances (physinv.solver.phase1).
        hot_start = elastic is None and Phase.PHASE2 in s.phases
        return self._built(f"phase1-{elastic}", lambda: self._steady_activation(phase1_program(
            self.transcription, self.identified()[0], initial=s.initial, elastic=elastic, precise=precise,
            hot_start=hot_start, excitation_bounds=self._excitation_bounds(), tendon=self.tendon,
            dynamics=self.dynamics)))

    @property
    def excitation_state(self) -> Any:
        """The calcium state of an output-map activation model (Audu, Hatze), else None
        (``physinv.solver.excitation_state``)."""
        from physinv.solver.excitation_state import ExcitationState

        return self._built("excitation_state", lambda: ExcitationState.of(self.activation, self.problem))

    def _excitation_bounds(self) -> Any:
        """Phase I's bounds of its excitation variable for output-map models (the steady activation's range)."""
        return None if self.excitation_state is None else self.excitation_state.steady_bounds()

    def _steady_activation(self, program: Any) -> Any:
        from physinv.solver.excitation_state import SteadyActivationPhase1

        return program if self.excitation_state is None else SteadyActivationPhase1(program, self.excitation_state)

    def phase2(self) -> Any:
        """The Phase II program (IPOPT options, scheme, initial condition and contraction of the settings;
        a = u without activation dynamics, ``dynamics``)."""
        from physinv.solver.phase2 import Phase2

        s = self.settings
        model = self.activation if self.dynamics else None
        return self._built("phase2", lambda: Phase2(self.transcription, model, scheme=s.scheme,
                                                    initial=s.initial, ipopt_options=s.ipopt_options,
                                                    contraction=s.contraction, precise=s.precise))


@dataclass
class Prepared:
    """A problem ready to solve: reserves added, blocks, closed-form actuator-only dofs."""

    problem: Problem
    settings: Settings
    blocks: list[PreparedBlock]
    actuator_only: ActuatorOnlyDofs
    prepare_s: float = 0.0
    tendons: Any = None  # the ``physinv.tendon_compliance.ComplianceChoice`` applied
    muscle_model: Any = None  # the ``physinv.muscle_model.MuscleModelChoice`` applied

    def block(self, which: str | int) -> PreparedBlock:
        """A block by label ("right", "left", …) or index."""
        if isinstance(which, str):
            for b in self.blocks:
                if b.label == which:
                    return b
            raise PhysinvInputError(f"no block {which!r}; blocks are {[b.label for b in self.blocks]}")
        if not 0 <= which < len(self.blocks):
            raise PhysinvInputError(f"block index {which} out of range: {len(self.blocks)} block(s) "
                                    f"{[b.label for b in self.blocks]}")
        return self.blocks[which]


def with_reserves(problem: Problem, optimal_force: float | None) -> Problem:
    """``problem`` with a reserve of ``optimal_force`` (N·m) on every muscle-driven dof lacking one."""
    if optimal_force is None:
        return problem
    muscle_dofs = [problem.dof_names[n] for n in np.flatnonzero(crossing_matrix(problem).any(axis=1))]
    return problem.replace(actuators=problem.actuators.with_reserves(muscle_dofs, optimal_force))


def prepare(problem: Problem, settings: Settings | None = None) -> Prepared:
    """Check ``settings`` against ``problem`` and split it into prepared blocks (see module docstring)."""
    settings = settings or Settings()
    with problem.naming():  # errors of the physiology's array functions name the muscles
        return _prepare(problem, settings, time.perf_counter())


def _warn_undetermined_controls(settings: Settings) -> None:
    """Warn when a two-control activation (Hatze's recruitment and stimulation rate, ``hatze2``) meets a
    cost without an excitation term: the activation then fixes only their product-like combination, so
    the cost does not determine the split and IPOPT wanders along it (measured from the CLI on the
    shared trials: gait2354 right cycle 358 / 1680 / 120 Phase II iterations, 47 s, one block only
    acceptable; with ``--objective excitation`` 143 / 110 / 34, 5.7 s; gait10dof18musc 211 / 216 ->
    62 / 91)."""
    if (ACTIVATION_MODELS[settings.activation].n_controls == 2 and Phase.PHASE2 in settings.phases
            and settings.objective.excitation == 0):
        warnings.warn(
            f"activation {settings.activation!r} has two controls per muscle (recruitment and stimulation rate) and "
            "this cost has no excitation term, so it does not determine how the two share each activation: Phase II "
            "wanders along that split (hundreds to thousands of iterations) and the split it returns is arbitrary. "
            "Give the rate a cost: --objective excitation (Σ rate², Settings(objective=Objective.preset('excitation')))",
            PhysinvDataWarning, stacklevel=3)


def _prepare(problem: Problem, settings: Settings, t0: float) -> Prepared:
    # compliant tendons where the settings say, before anything reads the flags (physinv.tendon_compliance);
    # a musculotendon its tendon model cannot represent is refused here, naming every such muscle
    from physinv.solver.linearize import check_musculotendon_lengths

    # the muscle model's rung first: it sets passive forces and the tendons, or replaces the muscles
    problem, tendon_setting, model_choice = apply_muscle_model(problem, settings.muscle_model, settings.tendon_compliance)
    problem, tendons = apply_tendon_compliance(problem, tendon_setting)
    if not ideal_force(settings.muscle_model):  # (the ideal force generator has no musculotendon)
        check_musculotendon_lengths(problem, np.asarray(problem.muscles.ignore_tendon_compliance, bool))
    check_emg_tracking(settings.objective, problem)
    _warn_undetermined_controls(settings)
    if Phase.PHASE2 in settings.phases:  # CasADi is loaded only when Phase II will run
        from physinv.solver.phase2 import check_ipopt_options

        check_ipopt_options(settings.ipopt_options)
    problem = with_reserves(problem, settings.reserves)
    # muscles sharing a fitted EMG scale factor are solved together (physinv.emg_tracking)
    blocks, only = decompose(problem, together=coupled_muscles(settings.objective, problem))
    return Prepared(problem, settings, [PreparedBlock(b, settings) for b in blocks], only,
                    time.perf_counter() - t0, tendons, model_choice)
