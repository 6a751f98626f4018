"""Property-based: no input makes the table reader, the problem-file loader or problem validation fail
with anything but the project's own clear errors (PhysinvInputError; PhysinvDataWarning warnings)."""
from __future__ import annotations

import io
import json
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st

from physinv.errors import PhysinvInputError
from physinv.experiments.synthetic import make_problem
from physinv.io.sto import PhysinvDataWarning, read_table
from physinv.physiology.contraction import MuscleParameters
from physinv.problem import Problem

FAST = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                      HealthCheck.too_slow])


def _only_our_errors(fn):
    """Run ``fn``; PhysinvInputError is fine; any other exception or warning category fails the test."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = fn()
        except PhysinvInputError as exc:
            assert str(exc), "errors must say what is wrong"
            out = None
    others = [w for w in caught if not issubclass(w.category, PhysinvDataWarning)]
    assert not others, [f"{w.category.__name__}: {w.message}" for w in others]
    return out


# ------------------------------------------------------------------------------------------ tables
CELL = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**30, 10**30).map(str),
    st.sampled_from(["nan", "-nan(ind)", "1.#INF", "inf", "", " ", "x", "1e400", "-1e-400", "0x10", "1_0", "1,5",
                     "time", "endheader", "\x00", "é"]),
    st.text(max_size=6),
)
ROW = st.lists(CELL, min_size=0, max_size=5)


@st.composite
def sto_text(draw) -> str:
    """Well-formed tables with at most one structural defect and random cells, so that the reader's
    deeper checks (duplicate rows, time order, finiteness, counts) are reached as often as the early ones."""
    defect = draw(st.sampled_from(["none"] * 6 + ["no_endheader", "bad_time_label", "comma", "truncate", "ragged"]))
    lines: list[str] = [draw(st.sampled_from(["Coordinates", "", "a=b=c"]))]
    lines += draw(st.lists(st.sampled_from(["version=1", "nRows=3", "nColumns=x", "inDegrees=yes", "inDegrees=no",
                                            "DataType=double", "free text", "nRows=-1"]), max_size=3))
    if defect != "no_endheader":
        lines.append(draw(st.sampled_from(["endheader", "EndHeader", " endheader "])))
    others = draw(st.lists(st.sampled_from(["q1", "q2", "q3", "hip_flexion_r", "/jointset/j/q/value", "q1", ""]),
                           max_size=3))
    labels = [draw(st.sampled_from(["Time", "t", ""])) if defect == "bad_time_label" else "time"] + others
    sep = "," if defect == "comma" else draw(st.sampled_from(["\t", " ", "\t\t"]))
    lines.append(sep.join(labels))
    if draw(st.booleans()):  # few sorted time stamps: repeated ones are common
        times = sorted(draw(st.lists(st.sampled_from([0.0, 0.01, 0.02]), min_size=2, max_size=6)))
    else:
        times = draw(st.lists(st.one_of(st.sampled_from([0.0, 0.01, 0.5, float("nan"), float("inf")]),
                                        st.floats(-1, 2)), max_size=6))
    width = len(labels) - 1
    for t in times:
        n = width if defect != "ragged" else draw(st.integers(0, width + 2))
        simple = st.sampled_from(["1.0", "2", "nan", "inf", "-inf", "1e400", "1.0000000001"])
        cells = draw(st.lists(simple if draw(st.sampled_from([True, True, False])) else CELL, min_size=n, max_size=n))
        lines.append(sep.join([repr(t)] + cells))
    text = "\n".join(lines) + "\n"
    if defect == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    return text


@FAST
@given(text=sto_text())
def test_read_table_structured_garbage(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("sto") / "t.sto"
    p.write_text(text, encoding="utf-8", errors="replace")
    t = _only_our_errors(lambda: read_table(p))
    if t is not None:  # what is returned is what it claims to be
        assert t.data.shape == (t.time.size, len(t.columns))
        assert np.all(np.isfinite(t.data)) and np.all(np.diff(t.time) > 0)


@FAST
@given(raw=st.binary(max_size=400))
def test_read_table_random_bytes(tmp_path_factory, raw):
    p = tmp_path_factory.mktemp("sto") / "t.mot"
    p.write_bytes(raw)
    _only_our_errors(lambda: read_table(p))


# ------------------------------------------------------------------------------------------ problem files
@pytest.fixture(scope="module")
def good_file(tmp_path_factory) -> Path:
    return make_problem(4, 6, 2, 60.0, seed=3).problem.save(tmp_path_factory.mktemp("p") / "good.npz")


@FAST
@given(cut=st.floats(0, 1), flips=st.lists(st.tuples(st.floats(0, 1), st.integers(1, 255)), max_size=4))
def test_load_truncated_or_corrupted_file(good_file, tmp_path_factory, cut, flips):
    data = bytearray(good_file.read_bytes())
    data = data[: int(cut * len(data))] if cut < 0.999 else data
    for pos, x in flips:
        if data:
            i = min(int(pos * len(data)), len(data) - 1)
            data[i] ^= x
    p = tmp_path_factory.mktemp("bad") / "bad.npz"
    p.write_bytes(bytes(data))
    _only_our_errors(lambda: Problem.load(p))


HEADER_VALUES = st.one_of(st.none(), st.integers(-3, 3), st.text(max_size=5), st.lists(st.text(max_size=3), max_size=3),
                          st.dictionaries(st.text(max_size=3), st.integers(), max_size=2), st.floats())
ARRAY_VALUES = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6).map(np.array),
    st.lists(st.text(max_size=3), max_size=3).map(lambda x: np.array(x, dtype=str)),
    st.just(np.zeros((0,))), st.just(np.zeros((2, 3, 4))), st.just(np.array(1e300)), st.just(np.array([True, False])),
    st.integers(-5, 5).map(np.array),
)


@FAST
@given(data=st.data())
def test_load_problem_file_with_mutated_contents(good_file, tmp_path_factory, data):
    with np.load(good_file, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["header"]))
    for key in data.draw(st.lists(st.sampled_from(sorted(header)), max_size=3, unique=True)):
        if data.draw(st.booleans()):
            header.pop(key)
        else:
            header[key] = data.draw(HEADER_VALUES)
    arrays["header"] = np.array(json.dumps(header) if data.draw(st.integers(0, 9)) else "{not json")
    for key in data.draw(st.lists(st.sampled_from(sorted(k for k in arrays if k != "header")), max_size=3, unique=True)):
        if data.draw(st.booleans()):
            arrays.pop(key)
        else:
            arrays[key] = data.draw(ARRAY_VALUES)
    p = tmp_path_factory.mktemp("mut") / "m.npz"
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    p.write_bytes(buf.getvalue())
    _only_our_errors(lambda: Problem.load(p))


@pytest.mark.parametrize("rows", [("nan", "1.0"), ("1.0", "nan"), ("inf", "-inf")])
def test_repeated_time_with_nan_against_a_number_is_a_clear_error(tmp_path, rows):
    p = tmp_path / "dup.sto"
    p.write_text(f"endheader\ntime\tq\n0.0\t{rows[0]}\n0.0\t{rows[1]}\n")
    with pytest.raises(PhysinvInputError, match=r"line 4: time 0.0 s repeats .*column 'q'"):
        read_table(p, allow_nonfinite=True)


def test_load_pickled_object_array_is_refused(tmp_path):
    p = tmp_path / "obj.npz"
    with zipfile.ZipFile(p, "w") as z:
        b = io.BytesIO()
        np.save(b, np.array([{"a": 1}], dtype=object), allow_pickle=True)
        z.writestr("header.npy", b.getvalue())
    with pytest.raises(PhysinvInputError, match="not a readable problem file"):
        Problem.load(p)


# ------------------------------------------------------------------------------------------ validation
FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


@st.composite
def problem_inputs(draw) -> dict:
    K = draw(st.integers(0, 5))
    N = draw(st.integers(0, 3))
    J = draw(st.integers(0, 4))
    base = make_problem(max(2, 2 * max(N, 1)), max(K, 2), max(N, 1), 60.0, seed=1).problem

    def arr(shape, good):
        kind = draw(st.sampled_from(["good", "good", "good", "random", "wrong_shape", "huge", "zero"]))
        if kind == "good":
            return good
        if kind == "random":
            return np.array(draw(st.lists(FLOATS, min_size=int(np.prod(shape)), max_size=int(np.prod(shape))))
                            ).reshape(shape)
        if kind == "wrong_shape":
            return np.ones(tuple(s + 1 for s in shape))
        if kind == "huge":
            return np.full(shape, 1e12)
        return np.zeros(shape)

    t_kind = draw(st.sampled_from(["uniform", "uniform", "decreasing", "jitter", "repeat", "random"]))
    t = np.arange(K) / 60.0
    if t_kind == "decreasing":
        t = t[::-1]
    elif t_kind == "jitter" and K > 2:
        t = t + np.r_[0, 1e-3, np.zeros(K - 2)]
    elif t_kind == "repeat" and K > 1:
        t[1] = t[0]
    elif t_kind == "random":
        t = np.array(draw(st.lists(FLOATS, min_size=K, max_size=K)))
    Rg = np.resize(base.moment_arms, (K, N, J)) if K * N * J else np.zeros((K, N, J))
    lmt_g = np.resize(base.lmt, (K, J)) if K * J else np.zeros((K, J))
    mp = base.muscles.to_arrays()
    fmax = np.resize(mp["max_isometric_force"], J) if J else np.zeros(0)
    if draw(st.booleans()):
        fmax = np.array(draw(st.lists(FLOATS, min_size=J, max_size=J)))
    names = [f"m{j}" for j in range(J)]
    if J > 1 and draw(st.integers(0, 5)) == 0:
        names[1] = names[0]
    return dict(time=t, dof_names=[f"d{n}" for n in range(N)], muscle_names=names,
                moment_arms=arr((K, N, J), Rg), joint_moments=arr((K, N), np.resize(base.joint_moments, (K, N))
                                                                 if K * N else np.zeros((K, N))),
                lmt=arr((K, J), lmt_g), vmt=arr((K, J), np.zeros((K, J))), fmax=fmax,
                tau=draw(st.sampled_from([0.015, 0.0, -1.0, float("nan"), 1e9])))


def _build(inp):
    J = len(inp["muscle_names"])
    muscles = MuscleParameters(max_isometric_force=inp["fmax"], optimal_fiber_length=np.full(J, 0.1),
                               tendon_slack_length=np.full(J, 0.2), pennation_angle_at_optimal=np.zeros(J),
                               max_contraction_velocity=np.full(J, 10.0))
    return Problem.build(time=inp["time"], dof_names=inp["dof_names"], muscle_names=inp["muscle_names"],
                         moment_arms=inp["moment_arms"], joint_moments=inp["joint_moments"], lmt=inp["lmt"],
                         vmt=inp["vmt"], muscles=muscles, activation_time_constant=inp["tau"])


def _validates(inp) -> bool:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PhysinvDataWarning)
            _build(inp)
        return True
    except PhysinvInputError:
        return False


@FAST
@given(inp=problem_inputs())
def test_build_only_clear_errors(inp):
    p = _only_our_errors(lambda: _build(inp))
    if p is not None:  # a problem that validates is sound
        assert p.n_samples >= 2 and np.all(np.diff(p.time) > 0)
        for a in (p.moment_arms, p.joint_moments, p.lmt, p.vmt):
            assert np.all(np.isfinite(a))
        assert np.all(np.abs(p.joint_moments) <= 1e6) and np.all(np.abs(p.moment_arms) <= 1.0)
        assert np.all(np.abs(p.moment_arms).max(axis=(0, 1)) > 1e-6)  # no muscle without a moment arm


def test_problem_inputs_reach_valid_and_invalid_problems():
    """The strategy above is not vacuous: it produces problems that validate and problems that do not
    (so both branches of test_build_only_clear_errors run)."""
    quiet = settings(max_examples=2000, deadline=None, database=None, derandomize=True,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    assert _validates(find(problem_inputs(), _validates, settings=quiet))
    assert not _validates(find(problem_inputs(), lambda inp: not _validates(inp), settings=quiet))
