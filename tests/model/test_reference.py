"""The reference solution against the spec's check values and an independent solution."""

import numpy as np
from scipy.integrate import solve_ivp

from rthshil.model.reference import reference_solution
from rthshil.model.scenario import load_scenario

from ..conftest import DATA


def test_reference_reproduces_the_check_values(table1_reference):
    s = table1_reference.summary()
    assert (s["contact_start_s"], s["contact_end_s"]) == (1.194, 2.783)
    assert abs(s["z0_m"] - 0.1134324) < 5e-8
    assert abs(s["z_min_m"] - 0.0966456) < 5e-8 and s["t_z_min_s"] == 1.978
    assert abs(s["z_end_m"] - 0.1134570) < 5e-8
    assert abs(s["force_min_n"] - -28.734) < 5e-4
    assert abs(s["force_max_n"] - 4.149) < 5e-4 and s["t_force_max_s"] == 2.793


def _independent(t_eval):
    """The spec's equations typed again, solved by LSODA with a tiny max step (no events)."""
    g, mN, mE, kN, dN, kE, dE = 9.81, 9.6187, 0.3813, 1e4, 500.0, 8650.0, 10.0
    kc, lam, LN, LE = 1e6, 1.5 * 0.2 * 1e6, 0.2, 0.1
    y0 = 0.013
    z0 = y0 + LE + mE * g / kE
    zex0 = z0 + LN + (mN + mE) * g / kN

    def f(t, s):
        z, zd, y, yd = s
        zex = zex0 - 0.01 * (1 - np.cos(2 * np.pi * 0.25 * t))
        zexd = -0.01 * 2 * np.pi * 0.25 * np.sin(2 * np.pi * 0.25 * t)
        F = kE * (z - y - LE) + dE * (zd - yd)
        d = max(0.0, -y)
        Fc = max(0.0, kc * d + lam * d * (-yd))
        return [zd, (kN * (zex - z - LN) + dN * (zexd - zd) - mN * g - F) / mN, yd, (F - mE * g + Fc) / mE]

    sol = solve_ivp(f, (0, 4), [z0, 0, y0, 0], method="LSODA", t_eval=t_eval, rtol=1e-12, atol=1e-14, max_step=2e-4)
    return sol.y


def test_reference_agrees_with_an_independent_solution_to_1e_6_m(table1_reference):
    z_ind = _independent(table1_reference.t)[0]
    assert np.max(np.abs(table1_reference.z - z_ind)) < 1e-6


def test_stiff_solvers_agree(table1, table1_reference):
    other = reference_solution(table1, method="BDF", rtol=1e-9)
    assert np.max(np.abs(other.z - table1_reference.z)) < 1e-8


def test_matrix_form_of_the_1dof_model_gives_the_same_reference(table1_reference):
    sc = load_scenario(DATA / "one_dof_matrices.toml")
    ref = reference_solution(sc, method="LSODA", rtol=1e-10)
    assert np.max(np.abs(ref.z - table1_reference.z)) < 1e-8
    assert np.max(np.abs(ref.force - table1_reference.force)) < 1e-4
