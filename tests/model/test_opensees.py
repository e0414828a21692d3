"""OpenSees as the numerical substructure: the same model as the built-in core gives the same
trials, a nonlinear frame yields, mistakes are configuration errors, and it runs in the loopback."""

import json
import subprocess
import sys

import numpy as np
import pytest

from rthshil.base.config import ConfigError, from_mapping, to_mapping
from rthshil.model.matrix_files import write_model
from rthshil.model.scenario import Scenario, load_scenario
from rthshil.model.shear_building import shear_building
from rthshil.studies.virtual import run_campaign
from rthshil.transfer.settings import TransferSettings

from ..helpers.opensees import needs_openseespy, ops_scenario

pytestmark = needs_openseespy


def test_the_opensees_model_gives_the_built_in_cores_trials(tmp_path):
    core = load_scenario(write_model(shear_building(3), tmp_path / "core", "core"))
    ops = ops_scenario(tmp_path)
    a = run_campaign(core, TransferSettings(0.01, 0.01, "ideal"), 3, with_reference=False)
    b = run_campaign(ops, TransferSettings(0.01, 0.01, "ideal"), 3, with_reference=False)
    # Newmark's average acceleration against ode3 at 1 ms: the same trials to a fraction of a
    # per cent, the interface within 10 um (4.4 um measured, after three trials of learning)
    assert [t.e_rms_rel for t in b.trials] == pytest.approx([t.e_rms_rel for t in a.trials], rel=5e-3)
    assert np.max(np.abs(a.last.z_cycle - b.last.z_cycle)) < 1e-5  # of a 10 mm stroke
    assert all(t.learned for t in b.trials)


def test_a_yielding_frame_is_not_the_linear_one(tmp_path):
    base = load_scenario("kist-table1")
    static = 3 * 9.6187 * base.g + base.static_interface_force_n
    lin = ops_scenario(tmp_path / "l")
    non = ops_scenario(tmp_path / "n", yield_force_n=1.001 * static, hardening=0.01)
    a = run_campaign(lin, TransferSettings(0.01, 0.01, "ideal"), 1, with_reference=False)
    b = run_campaign(non, TransferSettings(0.01, 0.01, "ideal"), 1, with_reference=False)
    assert b.trials[0].completed
    assert np.max(np.abs(a.last.z_cycle - b.last.z_cycle)) > 1e-5  # the first storey yielded


@pytest.mark.parametrize("change, message", [
    ({"script": "/nonexistent/model.py"}, "no such file"),
    ({"interface_node": 77}, "interface_node = 77"),
    ({"integrator": "Bogus 1 2"}, "integrator"),
])
def test_mistakes_in_the_opensees_table_are_config_errors(tmp_path, change, message):
    from rthshil.control.hybrid import HybridLoop

    data = to_mapping(ops_scenario(tmp_path))
    data["numerical"]["opensees"].update(change)
    with pytest.raises(ConfigError, match=message):
        HybridLoop(from_mapping(Scenario, data))


def test_a_broken_script_is_a_config_error(tmp_path):
    from rthshil.control.hybrid import HybridLoop

    sc = ops_scenario(tmp_path)
    (tmp_path / "ops" / "model.py").write_text("ops.model('basic', '-ndm', 1)\nraise ValueError('typo in line 2')\n")
    with pytest.raises(ConfigError, match="typo in line 2"):
        HybridLoop(sc)


def test_one_numerical_model_only(tmp_path):
    data = to_mapping(ops_scenario(tmp_path))
    data["numerical"]["matrices_files"] = {"mass": "m.npy", "damping": "c.npy", "stiffness": "k.npy",
                                           "base_stiffness": "kb.npy", "base_damping": "cb.npy",
                                           "constant_force": "f.npy"}
    with pytest.raises(ConfigError, match="not matrices_files and opensees"):
        from_mapping(Scenario, data)


def test_the_model_command_writes_an_opensees_scenario_that_virtual_runs(tmp_path):
    p = subprocess.run([sys.executable, "-m", "rthshil", "model", "shear-building", "--opensees", "--dofs", "10",
                        "--yield-force-n", "2000", "--out", str(tmp_path)], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    path = json.loads(p.stdout)["scenario"]
    q = subprocess.run([sys.executable, "-m", "rthshil", "virtual", "--trials", "2", "--scenario", path, "--quiet",
                        "--json", "-"], capture_output=True, text=True, timeout=300)
    assert q.returncode == 0, q.stderr
    out = json.loads(q.stdout)
    assert [t["completed"] for t in out["trials"]] == [True, True]
    assert out["trials"][1]["e_rms_rel"] < out["trials"][0]["e_rms_rel"]


