"""Hostile problem contents: wrong units, idle muscles, malformed problem files -> clear errors or documented repairs."""
from __future__ import annotations

import io
import json

import numpy as np
import pytest

from physinv.solver.blocks import MOMENT_ARM_TOLERANCE_M
from physinv.errors import PhysinvInputError
from physinv.experiments.synthetic import make_problem
from physinv.io.sto import PhysinvDataWarning
from physinv.problem import EMG, IDLE_MOMENT_ARM_M, Problem


@pytest.fixture(scope="module")
def base() -> Problem:
    return make_problem(6, 12, 3, 60.0, seed=2).problem


def rebuild(p: Problem, **changes) -> Problem:
    fields = dict(time=p.time, dof_names=p.dof_names, muscle_names=p.muscle_names, moment_arms=p.moment_arms,
                  joint_moments=p.joint_moments, lmt=p.lmt, vmt=p.vmt, muscles=p.muscles, emg=p.emg,
                  activation_time_constant=p.activation_time_constant, name="hostile",
                  deactivation_time_constant=p.deactivation_time_constant, actuators=p.actuators)
    fields.update(changes)
    return Problem.build(**fields)


@pytest.mark.parametrize("field, factor, match", [
    ("joint_moments", 1e6, r"joint_moments is .* N·m .* at t = .* s, dof 'dof\d' .*units look wrong \(N·mm"),
    ("moment_arms", 1000.0, r"moment_arms is .* m at t = .*, dof 'dof\d', muscle 'm\d' .*\(mm or cm instead of m\?\)"),
    ("lmt", 1000.0, r"lmt is .* m at t = .*, muscle 'm\d' .*units look wrong"),
    ("vmt", 1e5, r"vmt is .* m/s at .*mm/s instead of m/s"),
])
def test_wrong_units_are_refused_with_the_culprit_named(base, field, factor, match):
    with pytest.raises(PhysinvInputError, match=match):
        rebuild(base, **{field: np.asarray(getattr(base, field)) * factor})


def test_idle_muscle_is_removed_with_a_warning(base):
    R = np.array(base.moment_arms)
    R[:, :, 2] = 0.0
    emg = EMG(("ch2", "ch0", "loose"), np.full((base.n_samples, 3), 0.2), {"ch2": ("m2",), "ch0": ("m0", "m2")})
    with pytest.warns(PhysinvDataWarning, match=r"1 muscle\(s\) have zero moment arms .* removed .*\['m2'\]"):
        p = rebuild(base, moment_arms=R, emg=emg)
    assert p.muscle_names == tuple(m for m in base.muscle_names if m != "m2")
    assert p.moment_arms.shape == (base.n_samples, 3, 5) and p.muscles.n_muscles == 5
    assert p.provenance["dropped_idle_muscles"] == ["m2"]
    assert p.emg.channels == ("ch2", "ch0", "loose") and dict(p.emg.muscle_map) == {"ch0": ("m0",)}
    # a validated Problem never holds one: replace() refuses it, naming the muscle
    R2 = np.array(p.moment_arms)
    R2[:, :, 0] = 0.0
    with pytest.raises(PhysinvInputError, match=r"muscle\(s\) \['m0'\] have zero moment arms"):
        p.replace(moment_arms=R2)


def test_all_muscles_idle_is_an_error(base):
    with pytest.raises(PhysinvInputError, match="every muscle has zero moment arms"):
        rebuild(base, moment_arms=np.zeros_like(base.moment_arms))


def test_idle_threshold_is_the_block_crossing_threshold():
    assert IDLE_MOMENT_ARM_M == MOMENT_ARM_TOLERANCE_M


@pytest.mark.parametrize("what, value, match", [
    ("moment_arms", [["a"]], r"moment_arms must be numeric"),
    ("activation_time_constant", [0.01, 0.02], r"activation_time_constant must be a scalar or have one value per"),
    ("time", None, r"time must be 1-D|time must be numeric"),
])
def test_non_numeric_or_misshapen_inputs(base, what, value, match):
    with pytest.raises(PhysinvInputError, match=match):
        rebuild(base, **{what: value})


def _npz(arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


@pytest.mark.parametrize("mutate, match", [
    (lambda a, h: h.update(schema_version="1"), r"schema_version '1' is not an integer"),
    (lambda a, h: h.update(muscle_names=None), r"malformed problem file"),
    (lambda a, h: a.update(lmt=np.array(["x", "y"])), r"lmt must be numeric|malformed problem file"),
    (lambda a, h: a.pop("vmt"), r"lacks array 'vmt'"),
    (lambda a, h: a.update(header=np.array("[1, 2]")), r"header is not a JSON object"),
])
def test_malformed_problem_files(base, tmp_path, mutate, match):
    arrays = {k: np.asarray(v) for k, v in base.to_arrays().items()}
    header = json.loads(str(arrays["header"]))
    mutate(arrays, header)
    if "header" in arrays and str(arrays["header"]).startswith("{"):
        arrays["header"] = np.array(json.dumps(header))
    p = tmp_path / "m.npz"
    p.write_bytes(_npz(arrays))
    with pytest.raises(PhysinvInputError, match=match):
        Problem.load(p)


def test_truncated_problem_file(base, tmp_path):
    good = base.save(tmp_path / "g.npz")
    bad = tmp_path / "t.npz"
    bad.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(PhysinvInputError, match=r"t.npz is not a readable problem file \(corrupt or truncated\?\)"):
        Problem.load(bad)
