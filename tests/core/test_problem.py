"""Problem validation, files and block decomposition."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.solver.blocks import decompose
from physinv.errors import PhysinvInputError
from physinv.experiments.synthetic import make_problem
from physinv.problem import Problem
from tests.conftest import shared_path


@pytest.fixture(scope="module")
def problem():
    return make_problem(8, 30, 3, 60.0, seed=0, reserves=1.0).problem


def test_save_load_round_trip(tmp_path, problem):
    path = problem.save(tmp_path / "p.npz")
    back = Problem.load(path)
    assert back.content_hash() == problem.content_hash()
    np.testing.assert_array_equal(back.moment_arms, problem.moment_arms)
    assert back.actuators.names == problem.actuators.names
    assert back.dof_names == problem.dof_names and back.muscle_names == problem.muscle_names
    assert back.provenance["generator"] == problem.provenance["generator"]


def test_arrays_are_immutable(problem):
    with pytest.raises(ValueError):
        problem.joint_moments[0, 0] = 1.0


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda p: {"joint_moments": np.asarray(p.joint_moments)[:, :2]}, "joint_moments must have shape"),
        (lambda p: {"lmt": np.where(np.arange(p.n_samples)[:, None] == 3, np.nan, p.lmt)}, r"lmt has 8 non-finite.*t = 0.05 s, muscle .m0."),
        (lambda p: {"time": np.asarray(p.time)[::-1].copy()}, "time must increase"),
        (lambda p: {"time": np.asarray(p.time) ** 1.5}, "not uniform"),
        (lambda p: {"activation_time_constant": -np.asarray(p.activation_time_constant)}, "activation_time_constant must be positive"),
        (lambda p: {"min_excitation": np.full(p.n_muscles, 2.0)}, "excitation bounds"),
        (lambda p: {"muscle_names": ("m0",) * p.n_muscles}, "appears more than once"),
    ],
)
def test_validation_names_the_culprit(problem, change, match):
    with pytest.raises(PhysinvInputError, match=match):
        problem.replace(**change(problem))


def test_nan_moment_arm_names_dof_muscle_and_time(problem):
    R = np.array(problem.moment_arms)
    R[5, 1, 2] = np.inf
    with pytest.raises(PhysinvInputError, match=r"t = .* dof 'dof1'.*muscle 'm2'"):
        problem.replace(moment_arms=R)


def test_corrupt_and_truncated_files(tmp_path, problem):
    path = problem.save(tmp_path / "p.npz")
    data = path.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(PhysinvInputError, match="corrupt or truncated"):
        Problem.load(tmp_path / "trunc.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(PhysinvInputError):
        Problem.load(tmp_path / "junk.npz")
    with pytest.raises(PhysinvInputError, match="not found"):
        Problem.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(PhysinvInputError, match="not a physinv problem file"):
        Problem.load(tmp_path / "other.npz")


def test_resample_and_time_slice(problem):
    r = problem.resample(30.0)
    assert r.sample_rate == pytest.approx(30.0)
    np.testing.assert_allclose(r.joint_moments[1], problem.joint_moments[2])
    s = problem.time_slice(problem.time[3], problem.time[10])
    assert s.n_samples == 8
    with pytest.raises(PhysinvInputError, match="outside"):
        problem.time_slice(-1.0, 0.2)


def test_real_walking_bundle_splits_into_legs():
    p = Problem.load(shared_path("reference", "export", "3dwalking_dt0.01", "bundle.npz"))
    assert (p.n_samples, p.n_dofs, p.n_muscles) == (114, 29, 80)
    blocks, only = decompose(p)
    assert sorted(b.label for b in blocks) == ["left", "right"]
    for b in blocks:
        assert b.problem.n_muscles == 40 and b.problem.n_dofs == 5
        assert int(b.problem.actuators.is_reserve.sum()) == 5
    names = {p.dof_names[n] for n in only.dof_index}
    assert {"pelvis_tilt", "lumbar_extension", "arm_flex_r"} <= names
    assert only.infeasible == {}
    # closed-form controls meet the moments exactly
    B = p.actuation_matrix()[:, only.actuator_index]
    np.testing.assert_allclose((only.controls @ B.T)[:, only.dof_index], p.joint_moments[:, only.dof_index], atol=1e-9)
