"""maRTHS on the robot: the frame's joint in x and b through the emulated KR16, scored J1-J10 per
axis; the best of the project's controllers halves uncompensated tracking on both axes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from rthshil.model.marths import reference_response
from rthshil.model.multireference import multi_axis_reference
from rthshil.model.multiscenario import load_multi_axis_scenario
from rthshil.studies.benchmark_marths import Point, run_point
from rthshil.studies.marthscriteria import axis_criteria


def test_hybrid_model_is_the_frame_but_for_the_specimens_rotary_inertia():
    """The partition subtracts the specimen the lab puts back: numerical + specimen ~ the frame."""
    sc = load_multi_axis_scenario("marths-elcentro")
    hybrid = multi_axis_reference(sc)
    ref = reference_response(sc.excitation.ground_motion(), dt=sc.solver.dt_s)
    x = ref.x_m[:: sc.solver.command_every][: len(hybrid.z)]
    theta = ref.theta_rad[:: sc.solver.command_every][: len(hybrid.z)]
    assert np.max(np.abs(x)) == pytest.approx(3.99e-3, rel=0.02)
    assert np.std(hybrid.z[:, 0] - x) < 0.01 * np.std(x)
    assert np.std(hybrid.z[:, 1] - theta) < 0.01 * np.std(theta)


def test_criteria_of_a_perfect_and_a_late_measurement():
    t = np.arange(2000) * 0.004
    target = np.sin(2 * np.pi * 1.5 * t) * np.exp(-0.1 * t)
    same = axis_criteria(target, target, target, target, 0.004)
    assert same[0] == 0.0 and same[1] == 0.0 and same[3] is None
    late = np.interp(t - 0.012, t, target, left=0.0)
    j = axis_criteria(target, late, target, target, 0.004)
    assert j[0] == pytest.approx(12.0, abs=1.0) and j[1] > 5.0


@pytest.fixture(scope="module")
def short_runs():
    return {c: run_point(Point("elcentro", c, 0, duration_s=6.0, trials=3))["runs"][0] for c in ("none", "ats", "ilc")}


def test_best_controller_halves_uncompensated_tracking_on_both_axes(short_runs):
    none, ats = short_runs["none"], short_runs["ats"]
    assert not none["diverged"] and not ats["diverged"]
    for axis in ("x", "theta"):
        assert len(ats["J"][axis]) == 10
        assert ats["J"][axis][1] <= 0.5 * none["J"][axis][1], axis
    # the uncompensated loop lags by its round trip: 10 + 10 ms and the robot's own
    assert none["J"]["x"][0] >= 20.0 and ats["J"]["x"][0] < 0.5 * none["J"]["x"][0]


def test_ilc_learns_on_both_axes(short_runs):
    ilc, none = short_runs["ilc"], short_runs["none"]
    for axis in ("x", "theta"):
        assert ilc["J"][axis][1] < 0.5 * none["J"][axis][1], axis


def test_benchmark_command_writes_its_table(tmp_path):
    out = tmp_path / "m"
    run = subprocess.run([sys.executable, "-m", "rthshil", "benchmark", "marths", "--record", "elcentro",
                          "--controller", "none", "--duration-s", "7", "--workers", "1", "--out", str(out), "--quiet"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    doc = json.loads((out / "marths.json").read_text())
    (row,) = doc["runs"]
    assert row["record"] == "elcentro" and row["plant"] == "nominal" and row["controller"] == "none"
    assert set(row["J"]) == {"x", "theta"} and len(row["J"]["x"]) == 10 and row["diverged"] is False
    assert "| none | theta |" in (out / "marths.md").read_text()
    bad = subprocess.run([sys.executable, "-m", "rthshil", "benchmark", "marths", "--controller", "pid",
                          "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown pid" in bad.stderr


def test_a_record_that_is_no_whole_number_of_cycles(tmp_path):
    """The trial runs on to a whole command period; the criteria stop where the record does."""
    t = np.arange(0.0, 6.0025, 0.005)  # 6.0 s in 5 ms steps: 1500.6 cycles of 4 ms
    acc = np.where(t > 1.0, 2.0 * np.sin(2 * np.pi * 2.0 * t) * np.exp(-0.3 * (t - 1.0)), 0.0)
    path = tmp_path / "short.csv"
    np.savetxt(path, np.column_stack([t, acc]), delimiter=",", header="t_s,acc_m_s2")
    (row,) = run_point(Point(str(path), "none", 0, trials=1))["runs"]
    assert not row["diverged"] and row["J"]["x"][1] is not None and row["J"]["theta"][1] > 0
