"""A multi-axis scenario's values are checked when it is loaded."""

from __future__ import annotations

import pytest

from rthshil.base.config import ConfigError
from rthshil.model.multiscenario import is_multi_axis, load_multi_axis_scenario
from rthshil.model.overrides import apply_overrides


@pytest.fixture(scope="module")
def scenario():
    return load_multi_axis_scenario("kist-table1-3d")


@pytest.mark.parametrize("key, value, message", [
    ("axes", ["x", "q", "z"], "not an axis"),
    ("axes", ["x", "x", "z"], "named twice"),
    ("excitation.amplitude", [0.01, 0.02], "one value per axis"),
    ("numerical.stiffness", [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "not symmetric"),
    ("numerical.stiffness", [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "singular"),
    ("numerical.stiffness", [[1.0, 0.0], [0.0, 1.0]], "3 x 3"),
    ("numerical.damping", [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "semi-definite"),
    ("axis.x.lp", -0.5, "positive"),
    ("axis.a.lp", 0.5, "not an axis of this scenario"),
    ("ilc_coupling", "both", "must be one of"),
])
def test_bad_values_are_clear_errors(scenario, key, value, message):
    with pytest.raises(ConfigError, match=message):
        apply_overrides(scenario, {key: value})


def test_contact_specimen_cannot_turn(scenario):
    with pytest.raises(ConfigError, match="translations only"):
        apply_overrides(scenario, {"axes": ["x", "y", "z", "b"], "excitation.amplitude": [0, 0, 0.02, 0.01],
                                   "numerical.stiffness": [[1e4 if i == j else 0 for j in range(4)] for i in range(4)],
                                   "numerical.damping": [[0.0] * 4] * 4, "numerical.inertia_kg_m2": 0.1})


def test_axis_tuning_reaches_that_axis_only(scenario):
    sc = apply_overrides(scenario, {"axis.y.lp": 0.3, "axis.z.gd_kg_per_s": 400.0})
    assert sc.axis_ilc("y").lp == 0.3 and sc.axis_ilc("x").lp == scenario.ilc.lp
    assert sc.axis_npc("z").gd_kg_per_s == 400.0 and sc.axis_npc("x").gd_kg_per_s == scenario.npc.gd_kg_per_s


def test_which_scenarios_are_multi_axis(tmp_path):
    assert is_multi_axis("kist-table1-3d") and not is_multi_axis("kist-table1")
    f = tmp_path / "mine.toml"
    f.write_text('axes = ["z"]\n[excitation]\namplitude = [0.02]\n[numerical]\nstiffness = [[1e4]]\ndamping = [[500.0]]\n')
    assert is_multi_axis(f)
    assert load_multi_axis_scenario(f).name == "mine"
