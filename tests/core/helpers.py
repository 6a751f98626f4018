"""Test helpers for the solver core."""
from __future__ import annotations

import numpy as np

from physinv.physiology.contraction import MuscleParameters
from physinv.problem import Actuators, Problem


def stack_problems(a: Problem, b: Problem) -> Problem:
    """One problem holding two independent ones side by side (same time grid): 'legs' a and b."""
    Ka, Na, Ja = a.n_samples, a.n_dofs, a.n_muscles
    Nb, Jb = b.n_dofs, b.n_muscles
    R = np.zeros((Ka, Na + Nb, Ja + Jb))
    R[:, :Na, :Ja] = a.moment_arms
    R[:, Na:, Ja:] = b.moment_arms
    pa, pb = a.muscles.to_arrays(), b.muscles.to_arrays()
    params = MuscleParameters.from_arrays({k: np.concatenate([np.atleast_1d(pa[k]), np.atleast_1d(pb[k])]) for k in pa})
    acts = Actuators.build(
        [f"a_{n}" for n in a.actuators.names] + [f"b_{n}" for n in b.actuators.names],
        [f"a_{d}" for d in a.actuators.dof] + [f"b_{d}" for d in b.actuators.dof],
        np.concatenate([a.actuators.optimal_force, b.actuators.optimal_force]),
        np.concatenate([a.actuators.min_control, b.actuators.min_control]),
        np.concatenate([a.actuators.max_control, b.actuators.max_control]),
        np.concatenate([a.actuators.is_reserve, b.actuators.is_reserve]),
    )
    cat = lambda x, y: np.concatenate([x, y], axis=-1)  # noqa: E731
    return Problem.build(
        time=a.time, dof_names=[f"a_{d}" for d in a.dof_names] + [f"b_{d}" for d in b.dof_names],
        muscle_names=[f"a_{m}" for m in a.muscle_names] + [f"b_{m}" for m in b.muscle_names],
        moment_arms=R, joint_moments=cat(a.joint_moments, b.joint_moments), lmt=cat(a.lmt, b.lmt),
        vmt=cat(a.vmt, b.vmt), muscles=params,
        activation_time_constant=cat(a.activation_time_constant, b.activation_time_constant),
        deactivation_time_constant=cat(a.deactivation_time_constant, b.deactivation_time_constant),
        min_excitation=cat(a.min_excitation, b.min_excitation), max_excitation=cat(a.max_excitation, b.max_excitation),
        actuators=acts, name="stacked",
    )
