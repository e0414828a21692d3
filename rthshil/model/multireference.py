"""The reference solution of a multi-axis scenario: numerical and experimental substructure as
one monolithic model, no transfer system, solved to tight tolerances (pure).

What a multi-axis RTHS run is judged against, as the one-axis run against
:mod:`rthshil.model.reference`: the interface's position and force per axis at the command
instants. The contact specimen's state is its mass' position and velocity (x, y, z); the
coupled specimen's mass and damping join the numerical substructure's (its force is linear in
the interface's motion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .multinumerical import base_start, rest_vector, weight_vector
from .multiscenario import MultiAxisScenario
from .reference import integrate_piecewise


@dataclass(frozen=True)
class MultiAxisReference:
    t: np.ndarray  # command instants (s)
    z: np.ndarray  # (cycles, n): the interface's position
    force: np.ndarray  # (cycles, n): the interface force
    axes: tuple[str, ...] = ()

    def rms_against(self, z_meas: np.ndarray, force: np.ndarray) -> dict[str, np.ndarray]:
        """RMS of a trial's measured position and force against this reference, per axis."""
        c = min(len(self.t), len(z_meas))
        dz = z_meas[:c] - self.z[:c]
        df = force[:c] - self.force[:c]
        ok = np.all(np.isfinite(dz), axis=1) & np.all(np.isfinite(df), axis=1)
        return {"z": np.sqrt(np.mean(dz[ok] ** 2, axis=0)), "force": np.sqrt(np.mean(df[ok] ** 2, axis=0))}


def multi_axis_reference(scenario: MultiAxisScenario, cycles: int | None = None) -> MultiAxisReference:
    from scipy.integrate import solve_ivp

    cycles = cycles or scenario.trial_cycles + 1
    if scenario.numerical.model == "frame":
        return _frame_reference(scenario, np.arange(cycles) * scenario.solver.command_period_s)
    n = scenario.n
    m, c, k = scenario.matrices()
    minv = np.linalg.inv(m)
    rest, grav = rest_vector(scenario), weight_vector(scenario, m)
    cycles = cycles or scenario.trial_cycles + 1
    t_eval = np.arange(cycles) * scenario.solver.command_period_s
    t_end = t_eval[-1]
    sp = scenario.specimen
    z0 = scenario.z0

    b0 = base_start(scenario)
    half = 0.5 * np.asarray(scenario.excitation.amplitude, dtype=float)
    w = 2.0 * np.pi * scenario.excitation.frequency_hz

    def base(t: float) -> tuple[np.ndarray, np.ndarray]:  # as multinumerical.base_motion, one instant
        return b0 - half * (1.0 - np.cos(w * t)), -half * w * np.sin(w * t)

    if sp.model == "coupled":
        assert sp.coupled is not None
        ks, cs, ms = sp.coupled.matrices()
        static = scenario.static_interface_force_n
        m_all_inv = np.linalg.inv(m + ms)

        def rhs(t: float, s: np.ndarray) -> np.ndarray:
            p, v = s[:n], s[n:]
            b, bv = base(t)
            f_other = ks @ (p - z0) + cs @ v + static
            acc = m_all_inv @ (-c @ (v - bv) - k @ (p - b - rest) - grav - f_other)
            return np.concatenate([v, acc])

        sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([z0, np.zeros(n)]), method="Radau", t_eval=t_eval,
                        rtol=1e-9, atol=1e-12)
        p, v = sol.y[:n].T, sol.y[n:].T
        acc = np.array([rhs(t, s)[n:] for t, s in zip(sol.t, sol.y.T)])
        force = (p - z0) @ ks.T + v @ cs.T + acc @ ms.T + static
        return MultiAxisReference(sol.t, p, force, scenario.axes)

    s = sp.contact
    iz = scenario.z_index
    assert iz is not None
    ms_, kk, dd, rr = s.mass_kg, s.stiffness_n_per_m, s.damping_n_s_per_m, s.rest_length_m
    kc, lam, g = s.ground_stiffness_n_per_m, s.ground_damping, scenario.g
    ez = np.zeros(n)
    ez[iz] = 1.0

    def interface_force(p, v, y, yv):
        return kk * (p - y - rr * ez) + dd * (v - yv)

    def rhs(t: float, st: np.ndarray) -> np.ndarray:
        p, v, y, yv = st[:n], st[n:2 * n], st[2 * n:3 * n], st[3 * n:]
        b, bv = base(t)
        f = interface_force(p, v, y, yv)
        acc = minv @ (-c @ (v - bv) - k @ (p - b - rest) - grav - f)
        fc = max(0.0, -y[iz] * (kc - lam * yv[iz])) if y[iz] < 0 else 0.0
        yacc = (f - ms_ * g * ez + fc * ez) / ms_
        return np.concatenate([v, acc, yv, yacc])

    # the Jacobian: constant but for the contact's terms
    lin = np.zeros((4 * n, 4 * n))
    eye = np.eye(n)
    lin[:n, n:2 * n] = eye
    lin[n:2 * n, :n] = minv @ (-k - kk * eye)
    lin[n:2 * n, n:2 * n] = minv @ (-c - dd * eye)
    lin[n:2 * n, 2 * n:3 * n] = minv * kk
    lin[n:2 * n, 3 * n:] = minv * dd
    lin[2 * n:3 * n, 3 * n:] = eye
    lin[3 * n:, :n] = kk / ms_ * eye
    lin[3 * n:, n:2 * n] = dd / ms_ * eye
    lin[3 * n:, 2 * n:3 * n] = -kk / ms_ * eye
    lin[3 * n:, 3 * n:] = -dd / ms_ * eye
    iy, iv = 2 * n + iz, 3 * n + iz

    def jac(t: float, st: np.ndarray) -> np.ndarray:
        y, yv = st[iy], st[iv]
        if y >= 0 or -y * (kc - lam * yv) <= 0:
            return lin
        out = lin.copy()
        out[iv, iy] += -(kc - lam * yv) / ms_
        out[iv, iv] += lam * y / ms_
        return out

    y0 = z0 - (rr + ms_ * g / kk) * ez
    st0 = np.concatenate([z0, np.zeros(n), y0, np.zeros(n)])
    _, states = integrate_piecewise(rhs, st0, scenario, iy, "LSODA", 1e-10, 1e-13, jac=jac)
    every = scenario.solver.command_every
    states = states[:, ::every][:, :cycles]
    p, v, y, yv = (states[i * n:(i + 1) * n].T for i in range(4))
    return MultiAxisReference(t_eval[: len(p)], p, interface_force(p, v, y, yv), scenario.axes)


def _frame_reference(scenario: MultiAxisScenario, t_eval: np.ndarray) -> MultiAxisReference:
    """The frame less its specimen and the specimen as one model, Newmark at the solver's step."""
    from .marthsnumerical import hybrid_partition
    from .newmark import NewmarkStepper

    fm = hybrid_partition(scenario)
    spec = scenario.specimen.coupled
    assert spec is not None
    k2, c2, m2 = spec.matrices()
    dt, every = scenario.solver.dt_s, scenario.solver.command_every
    steps = (len(t_eval) - 1) * every
    ag = scenario.excitation.ground_motion().at(np.arange(steps + 1) * dt)
    stepper = NewmarkStepper(fm.stiffness, fm.damping, fm.mass, dt)
    mr = fm.mass @ fm.influence
    st = fm.selector.T
    z = np.zeros((len(t_eval), 2))
    force = np.zeros((len(t_eval), 2))
    for i in range(1, steps + 1):
        stepper.step(-mr * ag[i])
        if i % every == 0:
            j = i // every
            x, v, a = st @ stepper.u, st @ stepper.v, st @ stepper.a
            z[j], force[j] = x, k2 @ x + c2 @ v + m2 @ a
    return MultiAxisReference(t_eval, z, force, scenario.axes)
