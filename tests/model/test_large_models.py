"""Large numerical substructures: sparse stepping, matrix files, the shear building, the
reference of a file model, and the stability check of the step map."""

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sparse
from scipy.io import mmwrite

import rthshil.model.linear as linearmodel
from rthshil.base.config import ConfigError
from rthshil.model.integrators import LinearStepper, spectral_radius
from rthshil.model.matrix_files import load_matrix_files, write_model
from rthshil.model.scenario import MatrixFiles, load_scenario
from rthshil.model.shear_building import shear_building
from rthshil.model.substructure import NumericalSubstructure, numerical_substructure
from rthshil.studies.virtual import run_campaign
from rthshil.transfer.settings import TransferSettings


def _with(sc, method):
    return replace(sc, solver=replace(sc.solver, integrator=method))


@pytest.fixture(scope="module")
def chain60(tmp_path_factory):
    return load_scenario(write_model(shear_building(60, storey_stiffness_n_per_m=2e5), tmp_path_factory.mktemp("c60"),
                                     "chain60"))


@pytest.mark.parametrize("method", ["ode3", "rk4", "ode8", "exact"])
def test_the_sparse_step_is_the_dense_step_to_rounding(chain60, method, monkeypatch):
    sc = _with(chain60, method)
    fast = NumericalSubstructure(sc)
    assert fast.model.is_sparse and (fast.stepper.sparse or method != "ode3")
    monkeypatch.setattr(linearmodel, "SPARSE_MIN_DOF", 10**9)  # the same model, dense matrices
    dense = NumericalSubstructure(sc)
    assert not dense.model.is_sparse
    rng = np.random.default_rng(2)
    forces = 3.7 + rng.normal(0.0, 5.0, 1500)
    for f in forces:
        fast.step(f)
        dense.step(f)
    # both start from a static solve (sparse LU vs dense LU) of a chain's stiffness, whose
    # condition number (about n^2) scales the rounding: 1e-10 of the state is that rounding
    scale = np.max(np.abs(dense.state))
    assert np.max(np.abs(fast.state - dense.state)) < 1e-10 * scale
    assert fast.z == pytest.approx(dense.z, abs=1e-10)


def test_a_stepped_chain_converges_with_the_order_of_its_integrator(chain60):
    steppers = {m: NumericalSubstructure(_with(chain60, m)) for m in ("ode3", "rk4", "ode8", "exact")}
    for _ in range(2000):
        for s in steppers.values():
            s.step(10.0)
    z = {m: s.z for m, s in steppers.items()}
    assert abs(z["rk4"] - z["ode8"]) < 1e-11 < abs(z["ode3"] - z["ode8"]) < 1e-8
    # exact takes the base motion as linear over each step (first-order hold), the RK methods
    # sample it at their stages: they differ by that hold's error, O(h^2) of the base's acceleration
    assert abs(z["exact"] - z["ode8"]) < 1e-7


def test_one_storey_is_the_papers_substructure(table1, tmp_path):
    sc = load_scenario(write_model(shear_building(1), tmp_path, "one"))
    a = run_campaign(table1, TransferSettings(0.01, 0.01, "ideal"), 3, with_reference=False)
    b = run_campaign(sc, TransferSettings(0.01, 0.01, "ideal"), 3, with_reference=False)
    assert [t.e_rms_rel for t in b.trials] == pytest.approx([t.e_rms_rel for t in a.trials], rel=1e-9)


def test_matrix_files_load_in_every_format(tmp_path):
    model = shear_building(5)
    np.save(tmp_path / "m.npy", model.mass.toarray())
    mmwrite(str(tmp_path / "c.mtx"), model.damping)
    sparse.save_npz(tmp_path / "k.npz", model.stiffness)
    for name in ("base_stiffness", "base_damping", "constant_force"):
        np.save(tmp_path / f"{name}.npy", getattr(model, name))
    files = MatrixFiles(str(tmp_path / "m.npy"), str(tmp_path / "c.mtx"), str(tmp_path / "k.npz"),
                        *(str(tmp_path / f"{n}.npy") for n in ("base_stiffness", "base_damping", "constant_force")),
                        interface_dof=4)
    got = load_matrix_files(files)
    for name in ("mass", "damping", "stiffness"):
        a, b = getattr(got, name), getattr(model, name)
        a = a.toarray() if sparse.issparse(a) else a
        assert np.array_equal(a, b.toarray()), name
    assert np.array_equal(got.constant_force, model.constant_force)


@pytest.mark.parametrize("broken, message", [
    ("shape", "5 x 5, the stiffness is 4 x 4"), ("nan", "not finite"), ("suffix", "not .npy, .mtx or .npz"),
    ("missing", "cannot read"), ("dof", "interface_dof must be in 0..4"), ("mass", "must be positive"),
])
def test_bad_matrix_files_are_config_errors(tmp_path, broken, message):
    model = shear_building(5)
    paths = {}
    for name in ("mass", "damping", "stiffness"):
        m = getattr(model, name).toarray()
        if broken == "nan" and name == "damping":
            m[1, 1] = np.nan
        if broken == "mass" and name == "mass":
            m[0, 0] = -1.0
        np.save(tmp_path / f"{name}.npy", m)
        paths[name] = str(tmp_path / f"{name}.npy")
    if broken == "shape":
        np.save(tmp_path / "stiffness.npy", np.eye(4))
    if broken == "suffix":
        paths["damping"] = str(tmp_path / "damping.csv")
    if broken == "missing":
        paths["damping"] = str(tmp_path / "nothing.npy")
    for name in ("base_stiffness", "base_damping", "constant_force"):
        np.save(tmp_path / f"{name}.npy", getattr(model, name))
        paths[name] = str(tmp_path / f"{name}.npy")
    files = MatrixFiles(**paths, interface_dof=7 if broken == "dof" else 4)
    with pytest.raises(ConfigError, match=message):
        load_matrix_files(files)


def test_a_scenario_names_its_files_relative_to_itself(tmp_path, monkeypatch):
    path = write_model(shear_building(40), tmp_path / "model", "forty")
    monkeypatch.chdir(tmp_path.parent)
    sc = load_scenario(path)
    assert numerical_substructure(sc).n == 40 and numerical_substructure(sc).is_sparse


def test_the_reference_of_a_file_model_is_its_own(tmp_path, table1):
    from rthshil.model.reference import reference_solution

    sc = load_scenario(write_model(shear_building(1), tmp_path, "one"))
    a = reference_solution(table1, method="LSODA", rtol=1e-9, atol=1e-11)
    b = reference_solution(sc, method="LSODA", rtol=1e-9, atol=1e-11)
    assert np.max(np.abs(a.z - b.z)) < 1e-7 and np.max(np.abs(a.force - b.force)) < 1e-3


def test_an_explicit_integrator_too_coarse_for_the_model_is_refused_with_the_stable_ones(tmp_path):
    sc = load_scenario(write_model(shear_building(50, storey_stiffness_n_per_m=1e7), tmp_path, "stiff"))
    with pytest.raises(ConfigError) as e:
        NumericalSubstructure(_with(sc, "ode3"))
    text = str(e.value)
    assert "'ode3' is unstable" in text and "rk4, ode8, exact" in text and "solver.dt_s = 0.0005 s" in text
    # the stable ones run, and their step maps contract
    for method in ("rk4", "ode8", "exact"):
        assert NumericalSubstructure(_with(sc, method)).spectral_radius <= 1.0 + 1e-9


def test_the_refusal_is_exit_code_2_on_the_command_line(tmp_path):
    path = write_model(shear_building(50, storey_stiffness_n_per_m=1e7), tmp_path, "stiff")
    p = subprocess.run([sys.executable, "-m", "rthshil", "virtual", "--trials", "1", "--scenario", str(path),
                        "--set", "solver.integrator=ode3"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "unstable" in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_the_power_iteration_finds_growth_and_contraction():
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(500, 500)))
    for rho in (0.99, 1.01):
        phi = q @ np.diag(np.linspace(0.1, rho, 500)) @ q.T
        assert spectral_radius(phi, 4000) == pytest.approx(rho, abs=2e-3)


def test_the_exact_step_has_no_subnormal_entries():
    a = np.array([[0.0, 1.0], [-1e6, -2e3]])
    st = LinearStepper(a, np.zeros((2, 1)), np.zeros((2, 1)), 0.05, "exact")
    phi = st.phi.toarray() if sparse.issparse(st.phi) else st.phi
    tiny = np.finfo(float).tiny
    assert not np.any((phi != 0) & (np.abs(phi) < tiny))


def test_the_model_command_writes_a_scenario_that_runs(tmp_path):
    p = subprocess.run([sys.executable, "-m", "rthshil", "model", "shear-building", "--dofs", "200", "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    import json

    path = json.loads(p.stdout)["scenario"]
    q = subprocess.run([sys.executable, "-m", "rthshil", "virtual", "--trials", "1", "--scenario", path, "--json", "-"],
                       capture_output=True, text=True, timeout=300)
    assert q.returncode == 0, q.stderr
    out = json.loads(q.stdout)
    assert out["trials"][0]["completed"] and np.isfinite(out["trials"][0]["e_rms_rel"])
    bad = subprocess.run([sys.executable, "-m", "rthshil", "model", "shear-building", "--dofs", "0", "--out",
                          str(tmp_path / "x")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--dofs: must be at least 1" in bad.stderr
