"""The numerical substructure: a linear n-DOF model with base excitation and one interface DOF.

``M x'' + C x' + K x = kb zex + cb zex' + f0 - e_i F'ad``, with ``x`` absolute heights (m),
``zex`` the prescribed base height and ``F'ad`` the fed-back interface force (N, positive
pulling the interface down). The paper's model is n = 1: ``M = m_num``, ``C = cb = d_num``,
``K = kb = k_num``, ``f0 = -k_num L_N - m_num g``.

:class:`NumericalSubstructure` is the stepping object the hybrid loop drives: one call of
:meth:`step` per 1 kHz tick, with the force of that tick held over the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .integrators import LinearStepper
from .scenario import Scenario


@dataclass(frozen=True)
class LinearModel:
    """Matrices of the numerical substructure (SI units)."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    base_stiffness: np.ndarray
    base_damping: np.ndarray
    constant_force: np.ndarray
    interface_dof: int

    @property
    def n(self) -> int:
        return self.mass.shape[0]

    @property
    def selector(self) -> np.ndarray:
        e = np.zeros(self.n)
        e[self.interface_dof] = 1.0
        return e

    def static_displacement(self, zex: float, interface_force: float) -> np.ndarray:
        """Heights (m) in static equilibrium for base height ``zex`` and a constant force."""
        rhs = self.base_stiffness * zex + self.constant_force - self.selector * interface_force
        return np.linalg.solve(self.stiffness, rhs)

    def base_height_for(self, z_interface: float, interface_force: float) -> float:
        """The base height whose static equilibrium puts the interface at ``z_interface``."""
        unit = np.linalg.solve(self.stiffness, self.base_stiffness)[self.interface_dof]
        if abs(unit) < 1e-12:
            raise ValueError("the base does not move the interface statically (K^-1 kb = 0 there)")
        offset = self.static_displacement(0.0, interface_force)[self.interface_dof]
        return (z_interface - offset) / unit

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``s = [x, x']``; prescribed input ``p = [zex, zex']``; held input ``u = [1, F'ad]``."""
        n = self.n
        minv = np.linalg.inv(self.mass)
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -minv @ self.stiffness
        a[n:, n:] = -minv @ self.damping
        bp = np.zeros((2 * n, 2))
        bp[n:, 0] = minv @ self.base_stiffness
        bp[n:, 1] = minv @ self.base_damping
        bh = np.zeros((2 * n, 2))
        bh[n:, 0] = minv @ self.constant_force
        bh[n:, 1] = -minv @ self.selector
        return a, bp, bh


def numerical_substructure(scenario: Scenario) -> LinearModel:
    """The scenario's numerical substructure as matrices (1-DOF unless matrices are given)."""
    num = scenario.numerical
    if num.matrices is not None:
        m = num.matrices
        model = LinearModel(
            np.array(m.mass, dtype=float),
            np.array(m.damping, dtype=float),
            np.array(m.stiffness, dtype=float),
            np.array(m.base_stiffness, dtype=float),
            np.array(m.base_damping, dtype=float),
            np.array(m.constant_force, dtype=float),
            m.interface_dof,
        )
        if np.any(np.linalg.eigvalsh(0.5 * (model.mass + model.mass.T)) <= 0):
            raise ValueError("numerical.matrices.mass must be positive definite")
        return model
    k, d, mass = num.stiffness_n_per_m, num.damping_n_s_per_m, num.mass_kg
    return LinearModel(
        np.array([[mass]]),
        np.array([[d]]),
        np.array([[k]]),
        np.array([k]),
        np.array([d]),
        np.array([-k * num.rest_length_m - mass * scenario.g]),
        0,
    )


@dataclass(frozen=True)
class BaseMotion:
    """The prescribed base height ``zex(t) = zex0 - A/2 (1 - cos(2 pi fex t))`` (m, s)."""

    zex0: float
    amplitude_m: float
    frequency_hz: float

    def __call__(self, t):
        """Base height zex (m) and velocity (m/s) at time(s) ``t`` (s) into the trial."""
        a, w = self.amplitude_m, 2.0 * np.pi * self.frequency_hz
        return self.zex0 - 0.5 * a * (1.0 - np.cos(w * t)), -0.5 * a * w * np.sin(w * t)


def base_motion(scenario: Scenario, model: LinearModel | None = None) -> BaseMotion:
    """The scenario's base motion; ``zex0`` puts the interface at ``z0`` in static equilibrium."""
    model = model or numerical_substructure(scenario)
    zex0 = model.base_height_for(scenario.z0, scenario.static_interface_force_n)
    ex = scenario.excitation
    return BaseMotion(zex0, ex.amplitude_m, ex.frequency_hz)


class NumericalSubstructure:
    """Steps the numerical substructure through one trial at the scenario's fixed step.

    The base motion of the whole trial is known in advance, so its contribution to every
    step is computed once (:meth:`reset`); :meth:`step` then costs one small mat-vec.
    """

    def __init__(self, scenario: Scenario, method: str | None = None):
        self.scenario = scenario
        self.model = numerical_substructure(scenario)
        self.dt = scenario.solver.dt_s
        self.method = method or scenario.solver.integrator
        a, bp, bh = self.model.state_space()
        self.stepper = LinearStepper(a, bp, bh, self.dt, self.method)
        n = self.model.n
        self._iz, self._iv = self.model.interface_dof, n + self.model.interface_dof
        self.base = base_motion(scenario, self.model)
        x0 = self.model.static_displacement(self.base.zex0, scenario.static_interface_force_n)
        self.initial_state = np.concatenate([x0, np.zeros(n)])
        steps = scenario.trial_steps
        t0 = np.arange(steps) * self.dt
        self._forcing = self.stepper.prescribed_forcing(
            lambda t: np.column_stack(self.base(t)), t0
        )
        self._phi = self.stepper.phi
        self._h_one = self.stepper.h_held[:, 0].copy()
        self._h_force = self.stepper.h_held[:, 1].copy()
        # The paper's 1-DOF case (two states) runs in plain floats: numpy's per-call
        # overhead would be most of the cost of a 2x2 step. Same matrices, same result.
        self._scalar = n == 1
        if self._scalar:
            (p00, p01), (p10, p11) = self._phi.tolist()
            self._coef = (p00, p01, p10, p11, *self._h_one.tolist(), *self._h_force.tolist())
            self._f0 = self._forcing[:, 0].tolist()
            self._f1 = self._forcing[:, 1].tolist()
        self.reset()

    def reset(self) -> None:
        """Back to the trial's initial state (static equilibrium) at step 0."""
        self._state = self.initial_state.copy()
        self._zs, self._vs = float(self.initial_state[0]), float(self.initial_state[-1])
        self.k = 0

    @property
    def state(self) -> np.ndarray:
        """The full state [x, x'] (m, m/s)."""
        if self._scalar:
            return np.array([self._zs, self._vs])
        return self._state.copy()

    @property
    def z(self) -> float:
        """Interface displacement (m)."""
        return self._zs if self._scalar else float(self._state[self._iz])

    @property
    def zdot(self) -> float:
        """Interface velocity (m/s)."""
        return self._vs if self._scalar else float(self._state[self._iv])

    @property
    def steps_left(self) -> int:
        return len(self._forcing) - self.k

    def step(self, force_ad: float) -> None:
        """Advance one step with the interface force ``force_ad`` (N) held over it."""
        k = self.k
        if k >= len(self._forcing):
            raise IndexError("the trial is over: reset() before stepping again")
        if self._scalar:
            p00, p01, p10, p11, c0, c1, h0, h1 = self._coef
            z, v = self._zs, self._vs
            self._zs = p00 * z + p01 * v + self._f0[k] + c0 + h0 * force_ad
            self._vs = p10 * z + p11 * v + self._f1[k] + c1 + h1 * force_ad
        else:
            self._state = self._phi @ self._state + self._forcing[k] + self._h_one + self._h_force * force_ad
        self.k = k + 1
