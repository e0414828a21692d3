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

from ..base.config import ConfigError
from .integrators import METHODS, LinearStepper, spectral_radius
from .linear import LinearModel, as_sparse_if_structured
from .scenario import Scenario

# Models with more states than this step the prescribed input per step (a small product)
# instead of keeping every step's forcing of the trial in memory.
PRECOMPUTE_MAX_STATES = 64
STABLE_RADIUS = 1.0 + 1e-9  # a step map's spectral radius above this grows without bound
# Beyond 400 states the radius is a growth rate over one trial (power iteration), which a stable
# model's transient (a non-normal step map) can lift a little above 1: unstable there means a
# disturbance amplified more than this within one trial.
GROWTH_LIMIT = 1e8


def stable_radius_limit(states: int, steps: int) -> float:
    """The largest radius :func:`check_stable` accepts (see :data:`GROWTH_LIMIT`)."""
    return STABLE_RADIUS if states <= 400 else float(np.exp(np.log(GROWTH_LIMIT) / max(1, steps)))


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
        return as_sparse_if_structured(model)
    if num.matrices_files is not None:
        from .matrix_files import load_matrix_files

        return as_sparse_if_structured(load_matrix_files(num.matrices_files))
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
    zex0 = float(model.base_height_for(scenario.z0, scenario.static_interface_force_n))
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
        self.spectral_radius = check_stable(self.stepper, a, bp, bh, self.dt, self.method, scenario.trial_steps)
        n = self.model.n
        self._iz, self._iv = self.model.interface_dof, n + self.model.interface_dof
        self.base = base_motion(scenario, self.model)
        x0 = self.model.static_displacement(self.base.zex0, scenario.static_interface_force_n)
        self.initial_state = np.concatenate([x0, np.zeros(n)])
        steps = self._steps = scenario.trial_steps
        t0 = np.arange(steps) * self.dt
        base = lambda t: np.column_stack(self.base(t))  # noqa: E731
        # Small models keep every step's prescribed forcing of the trial (one add per step);
        # large ones keep the base motion at the stage times and one small matrix.
        self._per_step = 2 * n > PRECOMPUTE_MAX_STATES
        if self._per_step:
            self._samples = self.stepper.prescribed_samples(base, t0)
            self._g = _sparse_or_dense(self.stepper.prescribed_matrix())
        else:
            self._forcing = self.stepper.prescribed_forcing(base, t0)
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
        return self._steps - self.k

    def step(self, force_ad: float) -> None:
        """Advance one step with the interface force ``force_ad`` (N) held over it."""
        k = self.k
        if k >= self._steps:
            raise IndexError("the trial is over: reset() before stepping again")
        if self._scalar:
            p00, p01, p10, p11, c0, c1, h0, h1 = self._coef
            z, v = self._zs, self._vs
            self._zs = p00 * z + p01 * v + self._f0[k] + c0 + h0 * force_ad
            self._vs = p10 * z + p11 * v + self._f1[k] + c1 + h1 * force_ad
        elif self._per_step:
            s = self._phi @ self._state
            s += self._g @ self._samples[k]
            s += self._h_one
            s += self._h_force * force_ad
            self._state = s
        else:
            self._state = self._phi @ self._state + self._forcing[k] + self._h_one + self._h_force * force_ad
        self.k = k + 1


def _sparse_or_dense(m: np.ndarray):
    """A (states x inputs) matrix as CSR when mostly zero (the base acts on few DOF)."""
    if np.count_nonzero(m) > 0.25 * m.size:
        return m
    from scipy import sparse

    return sparse.csr_matrix(m)


def check_stable(stepper: LinearStepper, a, bp, bh, dt: float, method: str, steps: int = 4000) -> float:
    """The spectral radius of the step map; a :class:`ConfigError` when it exceeds 1 (the
    explicit method is unstable for the model at this step: the experiment would diverge),
    naming the integrators that are stable here and the step the chosen one would need."""
    limit = stable_radius_limit(stepper.phi.shape[0], steps)
    rho = spectral_radius(stepper.phi, steps)
    if rho <= limit:
        return rho
    if method == "exact":
        raise ConfigError(f"the numerical substructure itself is unstable (spectral radius of its exact step map "
                          f"{rho:.6g} > 1): check its stiffness and damping matrices")
    stable = []
    for other in METHODS:
        if other in (method, "exact"):
            continue
        if spectral_radius(LinearStepper(a, bp, bh, dt, other).phi, steps) <= limit:
            stable.append(other)
    stable.append("exact")  # the state-transition matrix is stable for any stable model
    step = ""
    h = dt
    for _ in range(12):  # the largest step dt / 2^k (down to dt / 4096) at which the method is stable
        h /= 2.0
        if spectral_radius(LinearStepper(a, bp, bh, h, method).phi, steps) <= limit:
            step = f"; or '{method}' at solver.dt_s = {h:.3g} s (with solver.command_every to keep the command period)"
            break
    raise ConfigError(
        f"solver.integrator = '{method}' is unstable for this numerical substructure at solver.dt_s = {dt:g} s "
        f"(spectral radius of its step map {rho:.6g} > 1: the experiment would diverge). Stable here: "
        f"{', '.join(stable)}{step}.")


def make_numerical(scenario: Scenario, method: str | None = None):
    """The scenario's numerical substructure as a stepping object: an OpenSees model
    (:class:`rthshil.opensees.OpenSeesSubstructure`) for ``[numerical.opensees]``, else the
    built-in linear core (:class:`NumericalSubstructure`)."""
    if scenario.numerical.opensees is not None:
        from .opensees import OpenSeesSubstructure

        return OpenSeesSubstructure(scenario)
    return NumericalSubstructure(scenario, method)

