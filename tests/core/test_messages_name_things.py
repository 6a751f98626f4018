"""Every error and warning of physinv's failure paths that concerns a muscle, dof, sample or channel
names it (and the time, in s), never by index alone (issue 29, item 2: "rigid tendon: lmt <=
tendon_slack_length ... (first: index (4, 6), muscle index 6)").

Each case triggers one failure path on a small problem whose muscles, dofs and EMG channels have
names, and the message must contain the name (and the time where a sample is meant) and no index.
"""
from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pytest

from physinv.errors import IndexedInputError, PhysinvDataWarning, PhysinvInputError
from physinv.experiments.synthetic import make_problem
from physinv.objective import Objective
from physinv.problem import EMG, Problem
from physinv.settings import Settings

MUSCLES = ("glmax_r", "iliacus_r", "vasti_r", "bflh_r", "soleus_r", "tibant_r")
DOFS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
CHANNELS = ("GMAX", "VL", "SOL", "TA")
INDEX_ONLY = re.compile(r"(muscle|dof|channel|column|sample) (index )?#?\d+|index \(?\d|\[\d+\]")


def named_problem() -> Problem:
    p = make_problem(6, 40, 3, 100.0, seed=2).problem
    emg = EMG(CHANNELS, np.full((p.n_samples, 4), 0.2),
              {"GMAX": ("glmax_r",), "VL": ("vasti_r",), "SOL": ("soleus_r",), "TA": ("tibant_r",)})
    return p.replace(muscle_names=MUSCLES, dof_names=DOFS, emg=emg)


P = named_problem()
T = P.time


def short_rigid_tendon():
    lmt = P.lmt.copy()
    lmt[7:9, 4] = 0.5 * P.muscles.tendon_slack_length[4]
    from physinv.solver.prepare import prepare

    prepare(P.replace(lmt=lmt), Settings())


def short_rigid_tendon_in_the_physiology():
    from physinv.physiology.contraction import rigid_tendon_force_model

    lmt = P.lmt.copy()
    lmt[7, 4] = 0.5 * P.muscles.tendon_slack_length[4]
    with P.naming():
        rigid_tendon_force_model(P.muscles, lmt, P.vmt)


def metabolic_objective_on_compliant_tendons():
    from physinv.solver.prepare import prepare

    settings = Settings(objective=Objective.preset("metabolic"), tendon_compliance="soleus_r", phases=("phase1",))
    for block in prepare(P, settings).blocks:
        block.transcription


def metabolic_cost_of_compliant_tendons():
    from physinv.solver.metabolics import metabolic_cost

    flags = np.ones(P.n_muscles, bool)
    flags[4] = False
    q = P.replace(muscles=dataclasses.replace(P.muscles, ignore_tendon_compliance=flags))
    metabolic_cost(q, np.full((q.n_samples, q.n_muscles), 0.1), np.full((q.n_samples, q.n_muscles), 0.1))


def nan_musculotendon_length():
    lmt = P.lmt.copy()
    lmt[12, 4] = np.nan
    P.replace(lmt=lmt)


def nan_moment_arm():
    r = P.moment_arms.copy()
    r[12, 1, 4] = np.inf
    P.replace(moment_arms=r)


def bad_time_constant():
    tau = np.asarray(P.activation_time_constant).copy()
    tau[4] = -0.01
    P.replace(activation_time_constant=tau)


def bad_parameter_in_a_problem_file():
    arrays = P.to_arrays()
    arrays["muscle_optimal_fiber_length"] = arrays["muscle_optimal_fiber_length"].copy()
    arrays["muscle_optimal_fiber_length"][4] = -0.1
    Problem.from_arrays(arrays, source="trial.npz")


def bad_parameter_on_the_problem():
    lopt = np.asarray(P.muscles.optimal_fiber_length).copy()
    lopt[4] = -0.1
    with P.naming():
        dataclasses.replace(P.muscles, optimal_fiber_length=lopt)


def activation_out_of_range_in_the_physiology():
    from physinv.physiology import discretization
    from physinv.physiology.activation import HeActivation

    u = np.full((P.n_samples, P.n_muscles), 0.2)
    u[12, 4] = 1.5
    with P.naming():
        discretization.simulate(HeActivation(0.011, 0.068), u, P.sample_period)


def nan_emg():
    data = np.array(P.emg.data)
    data[12, 2] = np.nan
    P.replace(emg=EMG(P.emg.channels, data, P.emg.muscle_map))


def emg_map_of_an_unknown_muscle():
    P.replace(emg=EMG(P.emg.channels, P.emg.data, {**P.emg.muscle_map, "SOL": ("soleus_l",)}))


def unknown_tendon_compliance_muscle():
    from physinv.tendon_compliance import apply_tendon_compliance

    apply_tendon_compliance(P, ("solues_r",))


def normalized_emg_reference():
    from physinv.signals.emg import normalize

    normalize(np.ones((5, 4)), [1.0, 1.0, 0.0, 1.0], CHANNELS)


def kinematics_with_a_gap():
    from physinv.plausibility import check_kinematics

    t = np.arange(0, 1.0, 0.01)
    q = np.tile(np.sin(t)[:, None], (1, 3))
    q[40, 2] = np.nan
    check_kinematics(t, list(DOFS), q, "walk_ik.mot", coordinate_columns=[0, 1, 2], model="model.osim",
                     window_s=(0.2, 0.8))


def compliant_curve_failure_in_the_linearization(monkeypatch):
    from physinv.solver import linearize

    def fail(params, lmt, vmt, n_points, curves):
        raise IndexedInputError("compliant tendon: no equilibrium at {at}", [("sample", 7), ("muscle", 0)])

    monkeypatch.setattr(linearize, "compliant_static_force_curve", fail)
    flags = np.ones(P.n_muscles, bool)
    flags[4] = False
    linearize.linearize_contraction(P.replace(muscles=dataclasses.replace(P.muscles, ignore_tendon_compliance=flags)))


CASES = {  # failure path: (trigger, the name it must say, the time it must say or None)
    "rigid tendon shorter than its slack length": (short_rigid_tendon, "soleus_r", "0.070"),
    "rigid tendon, physiology on the problem's arrays": (short_rigid_tendon_in_the_physiology, "soleus_r", "0.07"),
    "metabolic objective, compliant tendon": (metabolic_objective_on_compliant_tendons, "soleus_r", None),
    "metabolic cost, compliant tendon": (metabolic_cost_of_compliant_tendons, "soleus_r", None),
    "NaN lmt": (nan_musculotendon_length, "soleus_r", "0.12"),
    "inf moment arm": (nan_moment_arm, "soleus_r", "0.12"),
    "bad time constant": (bad_time_constant, "soleus_r", None),
    "bad parameter in a file": (bad_parameter_in_a_problem_file, "soleus_r", None),
    "bad parameter on the problem": (bad_parameter_on_the_problem, "soleus_r", None),
    "excitation out of [0, 1]": (activation_out_of_range_in_the_physiology, "soleus_r", "0.12"),
    "NaN EMG": (nan_emg, "SOL", "0.12"),
    "EMG mapped to an unknown muscle": (emg_map_of_an_unknown_muscle, "soleus_l", None),
    "unknown tendon-compliance muscle": (unknown_tendon_compliance_muscle, "solues_r", None),
    "EMG reference 0": (normalized_emg_reference, "SOL", None),
    "kinematics gap": (kinematics_with_a_gap, "ankle_angle_r", "0.4"),
    "compliant linearization": (compliant_curve_failure_in_the_linearization, "soleus_r", "0.07"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_failure_messages_name_the_muscle_dof_or_channel(case, monkeypatch):
    trigger, name, time = CASES[case]
    args = (monkeypatch,) if "monkeypatch" in trigger.__code__.co_varnames[:trigger.__code__.co_argcount] else ()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysinvDataWarning)
        with pytest.raises(PhysinvInputError) as e:
            trigger(*args)
    msg = str(e.value)
    assert name in msg, msg
    assert time is None or time in msg, msg
    assert not INDEX_ONLY.search(msg), msg


def test_infeasible_actuator_only_dof_says_when():
    from physinv.analysis.diagnostics import run_warnings as result_warnings

    class R:  # the fields the diagnostics read of a Result
        activation = np.zeros((3, 1))
        muscle_names = ("soleus_r",)
        blocks = ()
        actuator_only = {"infeasible": {"lumbar_extension": [0.51, 0.52, 0.6]}}

    text = " ".join(result_warnings(R()))
    assert "lumbar_extension" in text and "0.510–0.600 s" in text
