"""Order of accuracy of each integrator, and the linear stepper against the plain RK step."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rthshil.model.integrators import LinearStepper, rk_step, tableau

A = np.array([[0.0, 1.0], [-40.0, -1.5]])
BP = np.array([[0.0, 0.0], [1.0, 0.5]])
BH = np.array([[0.0], [-2.0]])
U = np.array([0.3])


def p(t):
    t = np.asarray(t, dtype=float)
    return np.column_stack([np.sin(3.0 * t), np.cos(2.0 * t)])


def f(t, s):
    return A @ s + BP @ p(t)[0] + BH @ U


def _exact(t_end):
    sol = solve_ivp(f, (0.0, t_end), [1.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-15)
    return sol.y[:, -1]


def _run_linear(method, h, t_end=1.0):
    st = LinearStepper(A, BP, BH, h, method)
    steps = round(t_end / h)
    forcing = st.prescribed_forcing(p, np.arange(steps) * h)
    s = np.array([1.0, 0.0])
    for k in range(steps):
        s = st.step(s, forcing[k], U)
    return s


@pytest.mark.parametrize("method, h", [("ode3", 0.02), ("rk4", 0.02), ("ode8", 0.1)])
def test_observed_order_matches_the_tableau(method, h):
    ref = _exact(1.0)
    e1 = np.linalg.norm(_run_linear(method, h) - ref)
    e2 = np.linalg.norm(_run_linear(method, h / 2) - ref)
    order = math.log2(e1 / e2)
    assert abs(order - tableau(method).order) < 0.35, order


def test_exact_method_is_second_order_only_through_the_input_hold():
    # With a constant prescribed input, the state-transition solution is exact.
    st = LinearStepper(A, BP, BH, 0.05, "exact")
    const = lambda t: np.tile([0.2, -0.1], (len(np.atleast_1d(t)), 1))
    forcing = st.prescribed_forcing(const, np.arange(20) * 0.05)
    s = np.array([1.0, 0.0])
    for k in range(20):
        s = st.step(s, forcing[k], U)
    sol = solve_ivp(lambda t, y: A @ y + BP @ [0.2, -0.1] + BH @ U, (0, 1), [1.0, 0.0],
                    method="DOP853", rtol=1e-13, atol=1e-15)
    assert np.max(np.abs(s - sol.y[:, -1])) < 1e-12
    # With a smooth input, first-order hold makes it second order.
    ref = _exact(1.0)
    e1 = np.linalg.norm(_run_linear("exact", 0.02) - ref)
    e2 = np.linalg.norm(_run_linear("exact", 0.01) - ref)
    assert abs(math.log2(e1 / e2) - 2.0) < 0.3


@pytest.mark.parametrize("method", ["ode3", "rk4", "ode8"])
def test_linear_stepper_is_the_same_rk_method_as_rk_step(method):
    h = 0.01
    st = LinearStepper(A, BP, BH, h, method)
    tab = tableau(method)
    s_lin = np.array([1.0, 0.0])
    s_rk = s_lin.copy()
    forcing = st.prescribed_forcing(p, np.arange(50) * h)
    for k in range(50):
        s_lin = st.step(s_lin, forcing[k], U)
        s_rk = rk_step(f, k * h, s_rk, h, tab)
    assert np.max(np.abs(s_lin - s_rk)) < 1e-12


@pytest.mark.parametrize("method, h", [("ode3", 0.05), ("rk4", 0.05), ("ode8", 0.25)])
def test_rk_step_order_on_a_nonlinear_ode(method, h):
    g = lambda t, y: np.array([-y[0] ** 2 + math.sin(t)])
    ref = solve_ivp(g, (0, 2), [1.0], method="DOP853", rtol=1e-13, atol=1e-16).y[0, -1]

    def run(step):
        y = np.array([1.0])
        for k in range(round(2 / step)):
            y = rk_step(g, k * step, y, step, tableau(method))
        return y[0]

    order = math.log2(abs(run(h) - ref) / abs(run(h / 2) - ref))
    assert abs(order - tableau(method).order) < 0.5, order


def test_unknown_integrator_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown integrator 'euler'"):
        tableau("euler")
