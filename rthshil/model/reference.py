"""The reference solution: both substructures integrated monolithically, no transfer system.

This is what an RTHS experiment should ideally reproduce. The coupled state
``[z, zdot, y, ydot]`` is integrated with SciPy's stiff ``Radau`` solver at tight tolerance.
The contact makes the right-hand side non-smooth at ``y = 0``; the integration stops there
(an event) and restarts, so that every piece is smooth and the solver keeps its order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .multiscenario import MultiAxisScenario
from .scenario import Scenario
from .substructure import base_motion, numerical_substructure


@dataclass(frozen=True)
class ReferenceSolution:
    """Samples at the integrator rate over one trial, ``t = 0 .. period`` inclusive."""

    t: np.ndarray
    z: np.ndarray
    zdot: np.ndarray
    y: np.ndarray
    force: np.ndarray

    def contact_interval(self) -> tuple[float, float]:
        """First and last sample time (s) with the lower mass on the ground (y < 0)."""
        on = np.flatnonzero(self.y < 0.0)
        if on.size == 0:
            return (float("nan"), float("nan"))
        return float(self.t[on[0]]), float(self.t[on[-1]])

    def summary(self) -> dict[str, float]:
        i_min = int(np.argmin(self.z))
        i_fmax = int(np.argmax(self.force))
        start, end = self.contact_interval()
        return {
            "contact_start_s": start,
            "contact_end_s": end,
            "z0_m": float(self.z[0]),
            "z_min_m": float(self.z[i_min]),
            "t_z_min_s": float(self.t[i_min]),
            "z_end_m": float(self.z[-1]),
            "force_min_n": float(self.force.min()),
            "force_max_n": float(self.force[i_fmax]),
            "t_force_max_s": float(self.t[i_fmax]),
        }

    def to_csv(self, path: str) -> None:
        data = np.column_stack([self.t, self.z, self.zdot, self.y, self.force])
        np.savetxt(path, data, delimiter=",", header="t,z,zdot,y,F", comments="", fmt="%.12g")


STIFF_METHODS = ("Radau", "BDF", "LSODA")


def reference_solution(
    scenario: Scenario, method: str = "Radau", rtol: float = 1e-10, atol: float = 1e-13
) -> ReferenceSolution:
    """Integrate the coupled system over one trial and sample it at the scenario's step.

    ``method`` is a ``scipy.integrate.solve_ivp`` method; the stiff ones are ``Radau``
    (default), ``BDF`` and ``LSODA``. Radau at rtol 1e-10 agrees with LSODA at 1e-11 on
    z to about 1e-12 m; LSODA is about ten times faster, which is why the virtual
    experiment uses it for its fidelity figures.
    """
    if scenario.numerical.opensees is not None:
        raise ValueError("no reference for an OpenSees substructure: the monolithic solution needs its "
                         "equations, which the OpenSees model holds")
    matrices = scenario.numerical.matrices is not None or scenario.numerical.matrices_files is not None
    if not scenario.specimen.has_contact:
        if matrices:
            raise ValueError(f"no reference for a '{scenario.specimen.model}' specimen on an n-DOF numerical "
                             "substructure: the structural specimens' reference is for the 1-DOF one")
        return structural_reference(scenario)
    if matrices:
        return _reference_matrix(scenario, method, rtol, atol)
    num, sp = scenario.numerical, scenario.specimen
    g = scenario.g
    kc, lam = sp.ground_stiffness_n_per_m, sp.ground_damping

    zex0, half_a = base_motion(scenario).zex0, 0.5 * scenario.excitation.amplitude_m
    w = 2.0 * math.pi * scenario.excitation.frequency_hz

    def rhs(t: float, s: np.ndarray) -> np.ndarray:
        z, zd, y, yd = s
        zex, zexd = zex0 - half_a * (1.0 - math.cos(w * t)), -half_a * w * math.sin(w * t)
        f = sp.stiffness_n_per_m * (z - y - sp.rest_length_m) + sp.damping_n_s_per_m * (zd - yd)
        fc = max(0.0, -y * (kc - lam * yd)) if y < 0.0 else 0.0
        zdd = (
            num.stiffness_n_per_m * (zex - z - num.rest_length_m)
            + num.damping_n_s_per_m * (zexd - zd)
            - num.mass_kg * g
            - f
        ) / num.mass_kg
        ydd = (f - sp.mass_kg * g + fc) / sp.mass_kg
        return np.array([zd, zdd, yd, ydd])

    s0 = np.array([scenario.z0, 0.0, scenario.y0, 0.0])
    t, states = integrate_piecewise(rhs, s0, scenario, 2, method, rtol, atol)
    z, zd, y, yd = states
    force = sp.stiffness_n_per_m * (z - y - sp.rest_length_m) + sp.damping_n_s_per_m * (zd - yd)
    return ReferenceSolution(t, z, zd, y, force)


def _reference_matrix(scenario: Scenario, method: str, rtol: float, atol: float) -> ReferenceSolution:
    """The same for an n-DOF numerical substructure given by matrices."""
    model = numerical_substructure(scenario)
    base = base_motion(scenario, model)
    a, bp, bh = model.state_space()
    sp, g = scenario.specimen, scenario.g
    kc, lam = sp.ground_stiffness_n_per_m, sp.ground_damping
    n2 = 2 * model.n
    iz, iv = model.interface_dof, model.n + model.interface_dof

    def rhs(t: float, s: np.ndarray) -> np.ndarray:
        x, y, yd = s[:n2], s[n2], s[n2 + 1]
        f = sp.stiffness_n_per_m * (x[iz] - y - sp.rest_length_m) + sp.damping_n_s_per_m * (x[iv] - yd)
        fc = max(0.0, -y * (kc - lam * yd)) if y < 0.0 else 0.0
        zex, zexd = base(t)
        dx = a @ x + bp @ np.array([zex, zexd]) + bh @ np.array([1.0, f])
        return np.concatenate([dx, [yd, (f - sp.mass_kg * g + fc) / sp.mass_kg]])

    # The Jacobian: constant but for the contact force's two entries (Hunt-Crossley, y < 0),
    # sparse for a sparse model. Given to the solver, it needs no finite differences of a
    # 2n + 2 state (n + 1 evaluations of rhs each time it refactors).
    ks, ds, m_exp = sp.stiffness_n_per_m, sp.damping_n_s_per_m, sp.mass_kg
    couple = np.zeros(n2)
    couple[iz], couple[iv] = ks, ds
    col = bh[:, 1:2]
    from scipy import sparse  # here, not at import: the reference is mostly read from the cache

    a_sp = sparse.csr_matrix(a)
    top = sparse.hstack([a_sp + sparse.csr_matrix(col) @ sparse.csr_matrix(couple[None, :]),
                         sparse.csr_matrix(col * -ks), sparse.csr_matrix(col * -ds)])
    row_y = sparse.csr_matrix(np.concatenate([np.zeros(n2), [0.0, 1.0]])[None, :])
    row_yd = np.concatenate([couple / m_exp, [-ks / m_exp, -ds / m_exp]])
    jac_const = sparse.vstack([top, row_y, sparse.csr_matrix(row_yd[None, :])], format="lil")
    dense_jac = method == "LSODA"  # LSODA takes a dense Jacobian only

    def jac(t: float, s: np.ndarray):
        y, yd = s[n2], s[n2 + 1]
        if y < 0.0 and -y * (kc - lam * yd) > 0.0:
            j = jac_const.copy()
            j[n2 + 1, n2] += -(kc - lam * yd) / m_exp
            j[n2 + 1, n2 + 1] += lam * y / m_exp
        else:
            j = jac_const
        return j.toarray() if dense_jac else j.tocsc()

    x0 = model.static_displacement(base.zex0, scenario.static_interface_force_n)
    s0 = np.concatenate([x0, np.zeros(model.n), [scenario.y0, 0.0]])
    # Measured on a 1000-DOF chain: with a sparse A a finite-difference Jacobian costs little
    # (each rhs is a sparse product) and beats handing the solver the matrix (LSODA 0.29 s vs
    # 0.87 s, Radau 2.4 s vs 7.1 s); with a dense A each rhs is a dense product, and the matrix
    # saves the solver n + 1 of them at every refactorisation.
    use_jac = not sparse.issparse(a)
    t, states = integrate_piecewise(rhs, s0, scenario, n2, method, rtol, atol, jac=jac if use_jac else None)
    z, zd, y, yd = states[iz], states[iv], states[n2], states[n2 + 1]
    force = sp.stiffness_n_per_m * (z - y - sp.rest_length_m) + sp.damping_n_s_per_m * (zd - yd)
    return ReferenceSolution(t, z, zd, y, force)


def structural_reference(scenario: Scenario, substeps: int = 16) -> ReferenceSolution:
    """The 1-DOF numerical substructure on a ``spring`` or ``bilinear`` specimen (which moves with
    the interface: its mass adds to the numerical one), RK4 at ``substeps`` per integrator step.

    The bilinear force is path-dependent, so no ODE solver steps over it: each RK4 stage takes the
    force the specimen would have at the stage's displacement from its state at the start of the
    sub-step (the specimen's own return mapping, :class:`~rthshil.model.specimen.BilinearSpecimen`),
    and the state is committed at the sub-step's end. Sixteen sub-steps of a 1 ms step agree with
    thirty-two to about 1e-10 m on kist-table1 (tests/model/test_specimens.py)."""
    from .specimen import BilinearSpecimen, SpringSpecimen, make_specimen

    sp = make_specimen(scenario)
    assert isinstance(sp, SpringSpecimen)
    num, g = scenario.numerical, scenario.g
    base = base_motion(scenario)
    zex0, half_a = base.zex0, 0.5 * scenario.excitation.amplitude_m
    w = 2.0 * math.pi * scenario.excitation.frequency_hz
    k_n, d_n, m_n, rest = num.stiffness_n_per_m, num.damping_n_s_per_m, num.mass_kg, num.rest_length_m
    m_s, c_s, weight = sp.m, sp.c, sp.weight
    m_tot = m_n + m_s
    z0 = scenario.z0
    bilinear = isinstance(sp, BilinearSpecimen)
    k_s = sp.k

    def restoring(r: float, u: float, u1: float) -> float:  # the specimen's force at u1 from state (r, u)
        if not bilinear:
            return k_s * u1
        trial = r + k_s * (u1 - u)
        hard, reach = sp.b * k_s * u1, (1.0 - sp.b) * sp.fy
        return min(max(trial, hard - reach), hard + reach)

    def acc(t: float, z: float, v: float, r: float, u: float) -> float:
        zex, zexd = zex0 - half_a * (1.0 - math.cos(w * t)), -half_a * w * math.sin(w * t)
        return (k_n * (zex - z - rest) + d_n * (zexd - v) - m_n * g - restoring(r, u, z - z0) - c_s * v
                - weight) / m_tot

    dt = scenario.solver.dt_s
    n = scenario.trial_steps + 1
    h = dt / substeps
    z, v, r, u = z0, 0.0, 0.0, 0.0
    out_z, out_v, out_f = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        t0 = i * dt
        a = acc(t0, z, v, r, u)
        out_z[i], out_v[i] = z, v
        out_f[i] = restoring(r, u, z - z0) + c_s * v + m_s * a + weight
        if i == n - 1:
            break
        for j in range(substeps):
            t = t0 + j * h
            k1v, k1a = v, acc(t, z, v, r, u)
            k2v, k2a = v + 0.5 * h * k1a, acc(t + 0.5 * h, z + 0.5 * h * k1v, v + 0.5 * h * k1a, r, u)
            k3v, k3a = v + 0.5 * h * k2a, acc(t + 0.5 * h, z + 0.5 * h * k2v, v + 0.5 * h * k2a, r, u)
            k4v, k4a = v + h * k3a, acc(t + h, z + h * k3v, v + h * k3a, r, u)
            z1 = z + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            v = v + h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a)
            r, u, z = restoring(r, u, z1 - z0), z1 - z0, z1
    t_out = np.arange(n) * dt
    return ReferenceSolution(t_out, out_z, out_v, np.full(n, np.nan), out_f)


def integrate_piecewise(rhs, s0, scenario: Scenario | MultiAxisScenario, iy: int, method: str, rtol: float,
                        atol: float, jac=None):
    """solve_ivp from contact event to contact event (``iy``: the state of the specimen mass'
    height); dense output sampled at every solver step of the trial."""
    from scipy.integrate import solve_ivp

    # the trial's whole length (a whole number of command periods, see Scenario.trial_cycles)
    period, dt = scenario.trial_duration_s, scenario.solver.dt_s
    t_out = np.arange(scenario.trial_steps + 1) * dt
    out = np.empty((len(s0), len(t_out)))

    t0, s = 0.0, np.asarray(s0, dtype=float)
    filled = 0
    while filled < len(t_out):
        # Watch for the next crossing of y = 0 in the direction that leaves the present side.
        y, ydot = s[iy], rhs(t0, s)[iy]
        above = y > 0.0 or (y == 0.0 and ydot > 0.0)

        def ground(t: float, state: np.ndarray) -> float:
            return state[iy]

        ground.terminal = True  # type: ignore[attr-defined]
        ground.direction = -1.0 if above else 1.0  # type: ignore[attr-defined]
        extra = {"jac": jac} if jac is not None and method in ("Radau", "BDF", "LSODA") else {}
        sol = solve_ivp(
            rhs, (t0, period), s, method=method, rtol=rtol, atol=atol,
            dense_output=True, events=ground, **extra,
        )
        if not sol.success:
            raise RuntimeError(f"reference integration failed at t = {sol.t[-1]:.6f} s: {sol.message}")
        t_end = sol.t[-1]
        last = sol.status == 0
        upto = len(t_out) if last else int(np.searchsorted(t_out, t_end, side="right"))
        if upto > filled:
            out[:, filled:upto] = sol.sol(t_out[filled:upto])
            filled = upto
        if last:
            break
        t0, s = float(sol.t_events[0][-1]), sol.y_events[0][-1].copy()
        s[iy] = 0.0  # exactly on the ground
    return t_out, out
