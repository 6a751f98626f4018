"""Synthetic muscle-redundancy problems of any size, feasible by construction.

The generator draws gait-like excitation bursts, simulates the exact activation dynamics with the
chosen discretization, turns activations into rigid-tendon Hill forces with realistic
musculotendon kinematics, and defines the joint moments as the moments those forces produce.
The problem is therefore exactly feasible without reserves, and its generating excitations,
activations and forces are returned beside it (``SyntheticProblem.truth``).

Moment arms follow a leg-like sign pattern: dofs form a chain; every muscle crosses one dof or
two adjacent dofs (biarticular), as a flexor (+) or extensor (−), with |r| in 1–6 cm varying
smoothly with time. Each dof gets at least one muscle of each sign, so moments of either sign
are reachable. ``square=True`` gives J = N with an invertible moment-arm matrix, where the
forces, activations and excitations that meet the moments are unique.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from identification.design import burst_signals
from physinv.errors import PhysinvInputError
from physinv.physiology import discretization
from physinv.physiology.activation import HeActivation
from physinv.physiology.contraction import MuscleParameters, rigid_tendon_force_model
from physinv.problem import Actuators, Problem, moment_sum


@dataclass(frozen=True)
class Truth:
    """The generating solution of a synthetic problem ([K, J] each)."""

    excitation: np.ndarray
    activation: np.ndarray
    force: np.ndarray


@dataclass(frozen=True)
class SyntheticProblem:
    problem: Problem
    truth: Truth


def moment_arm_pattern(n_muscles: int, n_dofs: int, rng: np.random.Generator, square: bool) -> np.ndarray:
    """[N, J] signed base moment arms (m)."""
    N, J = n_dofs, n_muscles
    R = np.zeros((N, J))
    if square:
        # Muscle j spans dof j (and j+1 for every other muscle): triangular, invertible.
        for j in range(J):
            R[j, j] = rng.uniform(0.02, 0.06) * (1 if j % 2 == 0 else -1)
            if j + 1 < N and j % 2 == 1:
                R[j + 1, j] = rng.uniform(0.01, 0.03) * rng.choice([-1, 1])
        return R
    for j in range(J):
        n = j % N
        sign = 1.0 if (j // N) % 2 == 0 else -1.0
        R[n, j] = sign * rng.uniform(0.01, 0.06)
        if n + 1 < N and rng.random() < 0.3:  # biarticular
            R[n + 1, j] = rng.choice([-1.0, 1.0]) * rng.uniform(0.01, 0.04)
    return R


def make_problem(
    n_muscles: int = 10,
    n_samples: int = 65,
    n_dofs: int = 4,
    sample_rate: float = 60.0,
    *,
    square: bool = False,
    activation_model: Any | None = None,
    scheme: str = discretization.DEFAULT_SCHEME,
    seed: int = 0,
    reserves: float | None = None,
    peak_excitation: float = 0.7,
    name: str | None = None,
) -> SyntheticProblem:
    """A feasible synthetic problem (see module docstring).

    Args:
        n_muscles, n_samples, n_dofs: J, K, N (square=True forces J = N).
        sample_rate: Hz.
        activation_model: the exact activation dynamics used to generate activations
            (default He et al. with 11/68 ms).
        scheme: discretization used to simulate them (use the one Phase II uses for exact recovery).
        reserves: add a reserve actuator of this optimal force (N·m) to every dof.
        peak_excitation: the generating excitations lie in [0.02, peak_excitation] (gait
            excitations rarely exceed 0.7; near 1 the identified linear model of Phase I, slower
            to activate than the He dynamics, may not reach the generated forces).
    """
    if square:
        n_muscles = n_dofs
    if n_muscles < 1 or n_dofs < 1 or n_samples < 2:
        raise PhysinvInputError(
            f"synthetic problem needs J >= 1, N >= 1, K >= 2; got J={n_muscles}, N={n_dofs}, K={n_samples}"
        )
    if not square and n_muscles < 2 * n_dofs:
        raise PhysinvInputError(
            f"a redundant synthetic problem needs at least 2 muscles per dof (J >= {2 * n_dofs}), got J={n_muscles}"
        )
    rng = np.random.default_rng(seed)
    K, J, N = n_samples, n_muscles, n_dofs
    ts = 1.0 / sample_rate
    t = np.arange(K) * ts
    model = activation_model if activation_model is not None else HeActivation(0.011, 0.068)
    u = burst_signals(J, K, ts, rng=int(rng.integers(2**31))).T  # [K, J]
    u = 0.02 + (peak_excitation - 0.02) * np.clip(u, 0.0, 1.0)
    a = discretization.simulate(model, u, ts, scheme=scheme, a0=u[0])
    params = MuscleParameters(
        max_isometric_force=rng.uniform(300.0, 3000.0, J),
        optimal_fiber_length=rng.uniform(0.05, 0.15, J),
        tendon_slack_length=rng.uniform(0.05, 0.30, J),
        pennation_angle_at_optimal=rng.uniform(0.0, 0.35, J),
        max_contraction_velocity=np.full(J, 10.0),
        ignore_passive_fiber_force=np.ones(J, bool),
        ignore_tendon_compliance=np.ones(J, bool),
    )
    lopt, lts = params.optimal_fiber_length, params.tendon_slack_length
    h = lopt * np.sin(params.pennation_angle_at_optimal)
    phase = rng.uniform(0, 2 * np.pi, J)
    period = max(t[-1], ts)
    nfl = 1.0 + 0.12 * np.sin(2 * np.pi * t[:, None] / period + phase[None, :])  # fiber length / lopt
    lm = nfl * lopt
    lmt = lts + np.sqrt(lm**2 - h**2)
    dnfl = 0.12 * 2 * np.pi / period * np.cos(2 * np.pi * t[:, None] / period + phase[None, :])
    vmt = (lm * dnfl * lopt) / np.sqrt(lm**2 - h**2)  # d lmt/dt of the constant-height model, m/s
    force_model = rigid_tendon_force_model(params, lmt, vmt)
    F = force_model.offset + force_model.slope * a
    base = moment_arm_pattern(J, N, rng, square)
    wobble = 1.0 + 0.15 * np.sin(2 * np.pi * t[:, None, None] / period + rng.uniform(0, 6, (1, N, J)))
    R = base[None, :, :] * wobble
    tau = moment_sum(R, F)
    dofs = [f"dof{n}" for n in range(N)]
    acts = Actuators.empty() if reserves is None else Actuators.empty().with_reserves(dofs, reserves)
    # LinearActivation has one time constant: it stands for both.
    tau_a = getattr(model, "tau_act", getattr(model, "tau", None))
    tau_d = getattr(model, "tau_deact", getattr(model, "tau", None))
    problem = Problem.build(
        time=t, dof_names=dofs, muscle_names=[f"m{j}" for j in range(J)], moment_arms=R, joint_moments=tau,
        lmt=lmt, vmt=vmt, muscles=params, activation_time_constant=tau_a, deactivation_time_constant=tau_d,
        min_excitation=0.0, max_excitation=1.0, actuators=acts,
        name=name or f"synthetic_J{J}_K{K}_N{N}{'_square' if square else ''}",
        provenance={"generator": "physinv.experiments.synthetic.make_problem", "seed": seed, "square": square,
                    "sample_rate_hz": sample_rate, "scheme": scheme, "activation_model": type(model).__name__},
    )
    return SyntheticProblem(problem, Truth(u, a, F))
