"""The one table of options: every flag and manifest key reaches Settings with its documented effect,
and the help, the docs and the Settings docstring list the same options with the same defaults."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from physinv.batch.options import build_settings, import_options, parse_options, transforms
from physinv.cli import build_parser
from physinv.errors import PhysinvInputError
from physinv.options import OPTIONS, markdown_reference, options_for, parsed_options
from physinv.settings import Settings, settings_from_options

REPO = Path(__file__).resolve().parents[2]

# One non-default value per option, as text (CLI/CSV), and the effect it must have.
NON_DEFAULT = {
    "objective": ("mocoinverse", lambda s: s.objective.excitation == 1.0 and s.objective.force == 0.0),
    "actuator_weight": ("3", lambda s: s.objective.actuator == 3.0 and s.objective.reserve == 3.0),
    "emg_weight": ("0.5", lambda s: s.objective.emg_tracking == 0.5),
    "metabolic_weight": ("0.01", lambda s: s.objective.metabolic == 0.01 and s.objective.activation == 1.0),
    "metabolic_model": ("bhargava", lambda s: s.objective.metabolic_model == "bhargava"),
    "activation": ("he", lambda s: s.activation == "he"),
    "smoothing": ("0.2", lambda s: s.smoothing == 0.2),
    "time_constants": ("0.02 0.07", lambda s: s.time_constants == (0.02, 0.07)),
    "scheme": ("trapezoidal", lambda s: s.scheme == "trapezoidal"),
    "initial": ("free", lambda s: s.initial == "free"),
    "identification_order": ("2", lambda s: s.identification_order == 2),
    "phases": ("phase1,classical", lambda s: s.phases == ("phase1", "classical")),
    "reserves": ("5", lambda s: s.reserves == 5.0),
    "contraction": ("exact", lambda s: s.contraction == "exact"),
    "curves": ("audu", lambda s: s.curves == "audu"),
    "tendon_compliance": ("soleus*,gas*", lambda s: s.tendon_compliance == ("soleus*", "gas*")),
    "muscle_model": ("h3", lambda s: s.muscle_model == "h3"),
    "synergies": ("4", lambda s: s.synergies == 4),
    "seed": ("7", lambda s: s.seed == 7),
    "precise": ("true", lambda s: s.precise is True),
    "certify": ("global", lambda s: s.certify == "global"),
    "certify_gap": ("1e-2", lambda s: s.certify_gap == 1e-2),
    "certify_time_limit_s": ("30", lambda s: s.certify_time_limit_s == 30.0),
    "parallel": ("false", lambda s: s.parallel is False),
    "ipopt_options": ("tol=1e-6", lambda s: s.ipopt_options == {"tol": 1e-6}),
    "time_limit_s": ("12", lambda s: s.time_limit_s == 12.0),
    "emg_mode": ("hybrid", lambda s: s.objective.emg.mode == "hybrid"),
    "emg_track": ("soleus,tibialis_anterior", lambda s: s.objective.emg.track == ("soleus", "tibialis_anterior")),
    "emg_scale_bounds": ("0.1 2", lambda s: s.objective.emg.scale_bounds == (0.1, 2.0)),
    "emg_scale_groups": ("calf=soleus+gastrocnemius",
                         lambda s: s.objective.emg.scale_groups == (("calf", ("soleus", "gastrocnemius")),)),
    "emg_scales": (str(REPO / "tests" / "data" / "emg_calibration_example.json"),
                   lambda s: dict(s.objective.emg.scales) == {"soleus": 0.6, "gastrocnemius": 0.25}
                   and dict(s.objective.emg.delays) == {"soleus": 0.02}),
    "emg_delays": ("soleus=0.03", lambda s: s.objective.emg.delays == (("soleus", 0.03),)),
    "emg_band": ("0.2", lambda s: s.objective.emg.band == 0.2),
    "emg_per_duration": ("true", lambda s: s.objective.emg.per_duration is True),
    "emg_reference": ("false", lambda s: s.objective.emg.reference is False),
}
TRANSFORMS = {"t0": ("0.5", 0.5), "t1": ("1.0", 1.0), "sample_rate": ("60", 60.0), "cycle": ("left", "left")}
IMPORTS = {"lowpass": ("6", 6.0), "model_processing": ("none", "none"),
           "emg_map": ("soleus=soleus_r+soleus_l", {"soleus": ["soleus_r", "soleus_l"]}),
           "coordinate_actuators": ("lumbar_extension:100:-1:1", (("lumbar_extension", 100.0, -1.0, 1.0),)),
           "assembly": ("opensim", "opensim"), "path_tables": ("5", 5.0), "muscle_paths": ("geometric", "geometric"), "import_cache": ("off", False),
           "emg_side": ("left", "left"), "emg_process": ("true", True), "emg_bandpass": ("10 300", (10.0, 300.0)),
           "emg_lowpass": ("8", 8.0), "emg_mvc": ("soleus=0.5", {"soleus": 0.5}),
           "active_force_width_scale": ("1.5", 1.5), "excitation_floor": ("model", "model"), "ground_forces": ("nearest_foot", "nearest_foot"),
           "residuals": ("400:300", (300.0, 400.0, 1.0)), "actuator_file": ("cmc_actuators.xml", "cmc_actuators.xml")}


def test_every_option_is_covered_here():
    assert set(OPTIONS) == set(NON_DEFAULT) | set(TRANSFORMS) | set(IMPORTS)


def _cli(command: str, name: str, text: str) -> list[str]:
    o = OPTIONS[name]
    value = text.split() if o.constraint.nargs else [text]
    return [o.cli_flag, *value]


@pytest.mark.parametrize("name", sorted(NON_DEFAULT))
@pytest.mark.parametrize("command", ["demo", "run", "random-starts"])
def test_cli_flag_reaches_settings(command, name):
    text, effect = NON_DEFAULT[name]
    if command not in OPTIONS[name].commands:
        pytest.skip(f"{command} has no {name}")
    head = ["random-starts", "p.npz"] if command == "random-starts" else [command]
    args = build_parser().parse_args(head + _cli(command, name, text))
    s = settings_from_options(parsed_options(args, command), command=command)
    assert effect(s), (name, s)
    default = settings_from_options({}, command=command)
    assert not effect(default), f"{name}={text} is also the default: the test proves nothing"


@pytest.mark.parametrize("name", sorted(NON_DEFAULT))
def test_manifest_key_reaches_settings(name):
    if not OPTIONS[name].in_manifest:
        pytest.skip(f"{name} is not a manifest column")
    text, effect = NON_DEFAULT[name]
    opts = parse_options({name: text}, "row 1")
    if OPTIONS[name].kind == "limit":
        assert opts[name] == 12.0  # the runner passes it as the trial's time limit
    else:
        assert effect(build_settings(opts)), name


@pytest.mark.parametrize("name", sorted(TRANSFORMS) + sorted(IMPORTS))
def test_transform_and_import_options_parse_alike(name):
    text, expected = {**TRANSFORMS, **IMPORTS}[name]
    opts = parse_options({name: text}, "row 1")
    assert opts[name] == expected
    kind_of = transforms if name in TRANSFORMS else import_options
    assert kind_of(opts) == {name: expected}
    command = "import"
    args = build_parser().parse_args(["import", "--model", "m.osim", "--coordinates", "q.sto", "--output", "o.npz",
                                      *_cli(command, name, text)])
    assert parsed_options(args, command)[name] == expected


def test_deprecated_spellings_still_work(capsys):
    args = build_parser().parse_args(["import", "--model", "m", "--coordinates", "q", "--output", "o",
                                      "--import-rate", "50"])
    assert parsed_options(args, "import")["sample_rate"] == 50.0
    assert "--import-rate is deprecated; use --sample-rate" in capsys.readouterr().err
    args = build_parser().parse_args(["demo", "--serial"])
    assert settings_from_options(parsed_options(args, "demo")).parallel is False
    assert "--serial is deprecated; use --parallel false" in capsys.readouterr().err
    args = build_parser().parse_args(["identify", "--fs", "60"])
    assert parsed_options(args, "identify")["sample_rate"] == 60.0
    assert parse_options({"order": "2", "time_limit": "3", "import_rate": "50"}, "row") == \
        {"identification_order": 2, "time_limit_s": 3.0, "sample_rate": 50.0}


@pytest.mark.parametrize("name, bad", [("sample_rate", "3"), ("sample_rate", "0"), ("smoothing", "-1"),
                                       ("seed", "-5"), ("seed", "1.5"), ("phases", "phase3"), ("reserves", "inf"),
                                       ("time_constants", "0.01"), ("activation", "hee"), ("emg_weight", "yes")])
def test_bad_values_are_refused_naming_the_option(name, bad):
    with pytest.raises(PhysinvInputError, match=f"{OPTIONS[name].cli_flag}: expected"):
        OPTIONS[name].parse(bad, OPTIONS[name].cli_flag)
    with pytest.raises(PhysinvInputError, match=f"column '{name}': expected"):
        parse_options({name: bad}, "row 1")


def test_settings_validates_with_the_table():
    with pytest.raises(PhysinvInputError, match=r"Settings.smoothing: expected a number in \(0, inf\)"):
        Settings(smoothing=0)
    with pytest.raises(PhysinvInputError, match="Settings.phases"):
        Settings(phases=("phase9",))
    assert Settings(seed=3).seed == 3


def _help_text(command: str) -> str:
    sub = build_parser()._subparsers._group_actions[0].choices[command]  # type: ignore[union-attr]
    return " ".join(sub.format_help().split())


@pytest.mark.parametrize("command", ["run", "demo", "batch", "random-starts", "import", "identify"])
def test_help_docs_and_docstring_list_the_same_options_and_defaults(command):
    help_text = _help_text(command)
    docs = (REPO / "docs" / "options.md").read_text()
    doc = " ".join((Settings.__doc__ or "").split())
    for o in options_for(command):
        assert o.cli_flag in help_text, (command, o.name)
        assert f"default {o.default_text(command)}" in help_text, (command, o.name)
        assert f"`{o.cli_flag}`" in docs and f"| {o.default_text()} |" in docs
        if o.kind in ("settings", "limit"):
            assert f"{o.name}: " in doc and f"default {o.default_text()}." in doc, o.name
            assert getattr(Settings(), o.name) == o.default or (o.default is None and getattr(Settings(), o.name) is None)


def test_docs_options_md_is_current():
    """docs/options.md is generated: `python -c "import physinv.options as o; print(o.markdown_reference(), end='')" > docs/options.md`."""
    assert (REPO / "docs" / "options.md").read_text() == markdown_reference()


@pytest.mark.parametrize("argv, needle", [
    (["identify", "--fs", "2"], "--sample-rate: expected a number in [10, 2000] Hz, got '2'"),
    (["run", "nowhere.npz", "--sample-rate", "3"], "--sample-rate: expected a number in [10, 2000] Hz, got '3'"),
    (["demo", "--ipopt-option", "tol_typo=1e-6", "--out", "{tmp}/d"], "IPOPT rejected option(s) tol_typo=1e-06"),
])
def test_bad_option_ends_in_one_error_line(argv, needle, tmp_path):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    r = subprocess.run([sys.executable, "-m", "physinv", *argv], capture_output=True, text=True, timeout=300)
    assert r.returncode != 0
    err = [line for line in r.stderr.splitlines() if "error" in line.lower()]
    assert len(err) == 1 and needle in err[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "d" / "summary.json").exists()


def test_excitation_floor_values():
    from physinv.options import OPTIONS

    o = OPTIONS["excitation_floor"]
    assert o.default == "auto" and o.parse("model", "--excitation-floor") == "model"
    assert o.parse("0", "--excitation-floor") == 0.0 and o.parse(0.02, "x") == 0.02
    for bad in ("1", "-0.1", "none", True):
        with pytest.raises(PhysinvInputError, match="auto`, `model` or a number in"):
            o.parse(bad, "--excitation-floor")
