"""Ground truths no inverse solver wrote: the self-consistency truth is recovered by physinv's inverse;
the kick meets its boundary conditions."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.experiments.ground_truth import leg

pytestmark = pytest.mark.skipif(not (leg.shared_root() / leg.GAIT_BUNDLE).exists(),
                                reason="../shared (the gait10dof bundle the leg's paths are fitted to) is absent")


def test_leg_paths_fit_the_gait_trial():
    from physinv.experiments.ground_truth.common import GROUPS

    paths = leg.fit_paths([g[1] for g in GROUPS], [g[2] for g in GROUPS])
    assert paths.fit_rms_m.max() < 1e-3  # m, on the 131 frames of the trial
    R = paths.moment_arms(np.array([0.2]), np.array([-0.5]))[0]
    assert R[0, 0] > 0.02 and R[1, 1] > 0.02 and R[0, 3] < -0.02 and R[1, 4] < -0.01  # flexors / extensors
    assert R[1, 0] == 0.0 and R[0, 1] == 0.0


def test_leg_dynamics_hanging_at_rest_needs_no_moment():
    ID, M, _ = leg.leg_inverse_dynamics()
    assert np.allclose(np.array(ID([0.0, 0.0], [0.0, 0.0], [0.0, 0.0])).ravel(), 0.0, atol=1e-12)
    # horizontal thigh, straight knee, at rest: the hip holds both segments' weight
    tau = np.array(ID([np.pi / 2, 0.0], [0.0, 0.0], [0.0, 0.0])).ravel()
    g = 9.81
    expected_hip = g * (leg.THIGH.mass * leg.THIGH.com + leg.SHANK.mass * (leg.THIGH.length + leg.SHANK.com))
    assert tau[0] == pytest.approx(expected_hip) and tau[1] == pytest.approx(g * leg.SHANK.mass * leg.SHANK.com)
    assert np.all(np.linalg.eigvalsh(np.array(M([0.3, -0.4]))) > 0)


@pytest.mark.slow
def test_self_consistency_truth_is_recovered_by_the_inverse():
    from physinv import solve
    from physinv.experiments.ground_truth import self_consistency
    from physinv.experiments.ground_truth.common import errors

    truth = self_consistency.generate()
    assert truth.info["status"] == "Solve_Succeeded" and truth.info["moment_residual_Nm"] < 1e-8
    result = solve(truth.problem)
    err = errors(truth, result.excitation, result.activation, result.force)
    assert err["u_max_rel_err"] <= 1e-4 and err["F_max_rel_err"] <= 1e-4
    assert result.objective == pytest.approx(truth.info["objective"], rel=1e-5)
    assert truth.excitation.max() > 0.1  # a movement that needs the muscles, not a trivial one


@pytest.fixture(scope="module")
def kick_truth():
    from physinv.experiments.ground_truth import kick

    return kick.generate()


@pytest.mark.slow
def test_kick_truth_meets_its_boundary_conditions(kick_truth):
    from physinv.experiments.ground_truth import kick

    info = kick_truth.info
    assert info["status"] == "Solve_Succeeded"
    b = info["boundary_errors"]  # of the tight-tolerance integration, not of the collocation
    assert abs(b["hip_rad"]) < 5e-3 and abs(b["knee_rad"]) < 5e-3 and abs(b["knee_velocity_rad_s"]) < 0.2
    assert b["knee_max_rad"] < kick.KNEE_LIMIT + 5e-3
    p = kick_truth.problem
    assert p.time[0] == 0.0 and p.time[-1] <= info["t_final_s"]
    # start: at rest at the start posture with calcium 0
    assert np.allclose(info["q"][0], kick.START) and np.allclose(info["qd"][0], 0.0)
    assert np.allclose(info["calcium"][0], 0.0)
    assert np.all(info["q"][:, 1] <= kick.KNEE_LIMIT + 5e-3)
    assert 0.1 < info["t_final_s"] < 1.0
    # the inverse's input is consistent: the truth's forces produce the joint moments
    R = p.moment_arms
    assert np.abs(np.einsum("knj,kj->kn", R, kick_truth.force) - p.joint_moments).max() < 1e-6
    assert np.all((kick_truth.excitation >= 0) & (kick_truth.excitation <= 1))


@pytest.mark.slow
def test_jump_truth_is_a_squat_jump_with_consistent_moments():
    from physinv.experiments.ground_truth import jump
    from physinv.io.opensim.importer import opensim_available

    if not opensim_available():  # the paths come from one OpenSim sweep (then cached)
        pytest.skip("opensim is not installed: the jump's muscle paths are computed by it")
    truth = jump.generate(intervals=30)
    info, p = truth.info, truth.problem
    assert info["status"] == "Solve_Succeeded" and info["path_fit_rms_mm"].max() < 1.0
    assert 0.1 < info["height_m"] < 0.8 and 0.15 < info["t_final_s"] < 1.0
    # starts at rest in the squat, foot flat (the heel spring carries part of the weight)
    assert np.allclose(info["qd"][0], 0.0) and np.allclose(info["q"][0, 1:], jump.JumpModel().squat()[1:])
    assert info["grf_N"][0, 1] == pytest.approx(info["body_mass_kg"] * 9.81, rel=1e-3)
    # the ground only pushes: toe reaction = GRF - heel spring >= 0 (to the integration's drift)
    toe = info["grf_N"][:, 1] - info["heel_force_N"]
    assert toe.min() > -0.02 * info["body_mass_kg"] * 9.81
    # the joint moments the inverse gets are the truth's muscle moments; the toe hinge carries none
    assert info["moment_residual_Nm"] < 1e-6 and info["toe_moment_Nm"] < 1e-6
    assert list(p.dof_names) == list(jump.JOINTS) and p.n_muscles == 8
    assert not p.muscles.ignore_tendon_compliance.any()
