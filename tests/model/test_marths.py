"""The maRTHS benchmark's reference frame against the benchmark's own check values: at intensity
0.4, El Centro moves joint 7 by about 4 mm and 0.010 rad (the benchmark's problem statement)."""

import numpy as np
import pytest

from rthshil.model.groundmotion import load_ground_motion
from rthshil.model.marths import CONDENSED_SPECIMEN, DAMPING_AT_RAD_S, load_frame, rayleigh, reference_response


def test_the_frame_is_the_benchmarks():
    fr = load_frame()
    assert fr.dofs == 29 and np.array_equal(fr.stiffness, fr.stiffness.T)
    assert np.linalg.eigvalsh(fr.stiffness).min() > 0  # fixed and pinned bases: no mechanism
    assert np.flatnonzero(fr.influence).tolist() == [12, 25, 26]  # DOFs 13, 26, 27 (1-based)
    assert fr.mass[26, 26] == pytest.approx(7680.9, abs=0.1)  # floor 1's lumped mass at DOF 27


def test_rayleigh_damping_is_5_percent_at_both_frequencies():
    m, k = np.eye(1), np.eye(1)
    c = rayleigh(m, k)[0, 0]
    for w in DAMPING_AT_RAD_S:  # one DOF of unit mass and stiffness k = w^2: zeta = c / (2 w)
        c_w = rayleigh(np.eye(1), np.eye(1) * w * w)[0, 0]
        assert c_w / (2.0 * w) == pytest.approx(0.05, rel=1e-12)
    assert c > 0


def test_el_centro_at_0_4_moves_joint_7_by_4_mm_and_0_010_rad():
    ref = reference_response(load_ground_motion("elcentro").scaled(0.4))
    s = ref.summary()
    assert s["x_peak_mm"] == pytest.approx(4.0, rel=0.05)
    assert s["theta_peak_rad"] == pytest.approx(0.010, rel=0.05)
    assert s["floor1_peak_mm"] < s["floor2_peak_mm"] < s["floor3_peak_mm"]
    # through the condensed specimen: forces up to about 0.9 kN and moments up to about 7.5 kN m
    # (the benchmark's figures: the coupling cancels most of K2's 9 kN for 4 mm)
    k = np.asarray(CONDENSED_SPECIMEN.stiffness)
    force, moment = np.max(np.abs(k @ np.vstack([ref.x_m, ref.theta_rad])), axis=1)
    assert force == pytest.approx(900.0, rel=0.05) and moment == pytest.approx(7500.0, rel=0.05)
