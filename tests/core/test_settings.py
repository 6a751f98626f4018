"""Settings: checked by the options table, cross-field rules, replace, to_dict."""
from __future__ import annotations

import pytest

from physinv.errors import PhysinvInputError
from physinv.objective import Objective
from physinv.settings import Settings, activation_model, settings_from_options


def test_defaults_are_the_tables():
    s = Settings()
    assert (s.activation, s.scheme, s.initial, s.phases, s.parallel) == \
        ("degroote_fregly", "backward_euler", "steady", ("phase1", "phase2"), "auto")


@pytest.mark.parametrize("kw, match", [
    ({"scheme": "exact_zoh"}, "no closed form for the DeGrooteFregly model"),
    ({"phases": ("phase2",)}, "hot-started by phase1"),
    ({"time_constants": (0.01, -1.0)}, r"Settings.time_constants: expected a number in \(0, 1\] s, got -1.0"),
    ({"objective": "stress2"}, "expected an Objective"),
])
def test_cross_field_and_type_errors(kw, match):
    with pytest.raises(PhysinvInputError, match=match):
        Settings(**kw)


def test_replace_refuses_unknown_fields_and_revalidates():
    s = Settings().replace(activation="he", scheme="exact_zoh")
    assert s.scheme == "exact_zoh"
    with pytest.raises(PhysinvInputError, match="unknown settings"):
        Settings().replace(shceme="trapezoidal")
    with pytest.raises(PhysinvInputError, match="Settings.seed"):
        Settings().replace(seed=-1)


def test_options_build_the_objective_once():
    s = settings_from_options({"objective": "stress3", "actuator_weight": 2.0, "emg_weight": 1.0})
    assert s.objective == Objective(force_power=3, actuator=2.0, reserve=2.0, emg_tracking=1.0)


def test_activation_models_from_the_registry_with_their_own_defaults():
    assert activation_model("he").tau_act == 0.011 and activation_model("degroote_fregly").tau_deact == 0.060
    assert activation_model("linear", 0.02).tau == 0.02
    with pytest.raises(PhysinvInputError, match="activation: expected one of"):
        activation_model("hill")


def test_to_dict_is_json_ready():
    import json

    d = Settings(time_constants=(0.02, 0.07)).to_dict()
    assert json.loads(json.dumps(d))["objective"]["activation"] == 1.0 and d["phases"] == ["phase1", "phase2"]
