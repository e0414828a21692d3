"""The numerical substructure of a multi-axis scenario: the interface body on a coupled spring
and damper to a moving base, stepped at the solver's fixed step (pure).

``M p'' + C (p' - b') + K (p - b - L e_z) = -m g e_z - F'ad`` over the interface's axes, ``p``
the interface's position (m, rad), ``b(t)`` the base's (the raised cosine of every axis, put so
that the interface starts at ``z0`` in static equilibrium with the static interface force), and
``F'ad`` the fed-back interface force per axis (N, N m; positive pulling the interface toward
negative). The same :class:`~rthshil.model.integrators.LinearStepper` as the one-axis core
steps it: state ``[p, p']``, prescribed input ``[b, b']``, held input ``[1, F'ad]``.
"""

from __future__ import annotations

from typing import Protocol, Sequence

import numpy as np

from .integrators import LinearStepper
from .multiscenario import MultiAxisScenario
from .substructure import check_stable


def base_start(scenario: MultiAxisScenario) -> np.ndarray:
    """The base's position at t = 0 that puts the interface at ``z0`` in static equilibrium."""
    m, _, k = scenario.matrices()
    rhs = weight_vector(scenario, m) + scenario.static_interface_force_n
    return scenario.z0 - rest_vector(scenario) + np.linalg.solve(k, rhs)


def rest_vector(scenario: MultiAxisScenario) -> np.ndarray:
    r = np.zeros(scenario.n)
    if scenario.z_index is not None:
        r[scenario.z_index] = scenario.numerical.rest_length_m
    return r


def weight_vector(scenario: MultiAxisScenario, m: np.ndarray) -> np.ndarray:
    """The interface body's weight per axis (N), along -z: returned as its magnitude on z."""
    w = np.zeros(scenario.n)
    if scenario.z_index is not None:
        w[scenario.z_index] = m[scenario.z_index, scenario.z_index] * scenario.g
    return w


def base_motion(scenario: MultiAxisScenario, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The base's position and velocity per axis at the times ``t`` (s): shape (len(t), n)."""
    t = np.asarray(t, dtype=float)[:, None]
    a = np.asarray(scenario.excitation.amplitude, dtype=float)[None, :]
    w = 2.0 * np.pi * scenario.excitation.frequency_hz
    b0 = base_start(scenario)[None, :]
    return b0 - 0.5 * a * (1.0 - np.cos(w * t)), -0.5 * a * w * np.sin(w * t)


def state_space(scenario: MultiAxisScenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A``, ``Bp`` (input ``[b, b']``), ``Bh`` (input ``[1, F'ad]``) of the state ``[p, p']``."""
    m, c, k = scenario.matrices()
    n = scenario.n
    minv = np.linalg.inv(m)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ k
    a[n:, n:] = -minv @ c
    bp = np.zeros((2 * n, 2 * n))
    bp[n:, :n] = minv @ k
    bp[n:, n:] = minv @ c
    bh = np.zeros((2 * n, 1 + n))
    bh[n:, 0] = minv @ (k @ rest_vector(scenario) - weight_vector(scenario, m))
    bh[n:, 1:] = -minv
    return a, bp, bh


def interface_receptance(scenario: MultiAxisScenario, freqs_hz: np.ndarray) -> np.ndarray:
    """``H(f) = (K - w^2 M + j w C)^-1`` (m/N per axis pair): the interface's motion per force,
    shape (len(f), n, n); of the frame's joint for ``numerical.model = "frame"``."""
    if scenario.numerical.model == "frame":
        from .marthsnumerical import frame_receptance

        return frame_receptance(scenario, freqs_hz)
    m, c, k = scenario.matrices()
    w = 2.0 * np.pi * np.asarray(freqs_hz, dtype=float)
    return np.linalg.inv(k[None] - (w * w)[:, None, None] * m[None] + 1j * w[:, None, None] * c[None])


class MultiNumericalSubstructure:
    """Steps the interface body through one trial, one call of :meth:`step` per solver step."""

    def __init__(self, scenario: MultiAxisScenario, method: str | None = None):
        self.scenario = scenario
        self.n = n = scenario.n
        self.dt = scenario.solver.dt_s
        self.method = method or scenario.solver.integrator
        a, bp, bh = state_space(scenario)
        self.stepper = LinearStepper(a, bp, bh, self.dt, self.method)
        self.spectral_radius = check_stable(self.stepper, a, bp, bh, self.dt, self.method, scenario.trial_steps)
        steps = self._steps = scenario.trial_steps
        t0 = np.arange(steps) * self.dt
        forcing = self.stepper.prescribed_forcing(lambda t: np.column_stack(base_motion(scenario, t)), t0)
        phi = self.stepper.phi
        phi = np.asarray(phi.toarray() if self.stepper.sparse else phi)  # a few axes: dense
        forcing += self.stepper.h_held[:, 0]  # the constant input, folded into each step's
        self.initial_state = np.concatenate([scenario.z0, np.zeros(n)])
        # linear: the state is the free response (the base's motion, no interface force; the same
        # every trial, worked out once) plus the response to F'ad, stepped by one product per step
        # ([y(k+1)] = [Phi | H_F] [y(k), F'ad(k)]) into the other of two buffers
        free = np.empty((steps + 1, 2 * n))
        free[0] = self.initial_state
        for k in range(steps):
            free[k + 1] = phi @ free[k] + forcing[k]
        self._free = free
        self._step_matrix = np.hstack([phi, self.stepper.h_held[:, 1:]])
        self._buffers = (np.zeros(3 * n), np.zeros(3 * n))
        self._heads = tuple(b[: 2 * n] for b in self._buffers)  # the forced state, views
        self.reset()

    def reset(self) -> None:
        for b in self._buffers:
            b[:] = 0.0
        self._cur = 0
        self.k = 0
        self._state_k = -1  # no state worked out yet

    def _state(self) -> list[float]:
        """The state as floats, worked out once per step (the loop asks before the step and the
        cycle's end after the last one: the next cycle's first step asks again)."""
        if self._state_k != self.k:
            self._state_k = self.k
            self._state_now = np.add(self._free[self.k], self._heads[self._cur]).tolist()
        return self._state_now

    @property
    def z(self) -> np.ndarray:
        """The interface's position per axis (m, rad)."""
        return np.array(self._state()[: self.n])

    @property
    def zdot(self) -> np.ndarray:
        return np.array(self._state()[self.n:])

    def values(self) -> tuple[list[float], list[float]]:
        """The position and velocity per axis as floats (what the loop's per-step arithmetic uses)."""
        s = self._state()
        return s[: self.n], s[self.n:]  # new lists: the caller may keep them

    @property
    def observed(self) -> np.ndarray:
        """What a run records beside the interface: nothing for the interface body."""
        return np.zeros(0)

    def save(self) -> tuple:
        """The state now, to go back to (:meth:`restore`): the step, and the forced state."""
        return self.k, self._cur, self._heads[self._cur].copy()

    def restore(self, saved: tuple) -> None:
        self.k, self._cur, head = saved
        self._heads[self._cur][:] = head
        self._state_k = -1

    def step(self, force_ad: Sequence[float] | np.ndarray) -> None:
        """Advance one step with the interface forces ``force_ad`` (N, N m) held over it."""
        k = self.k
        if k >= self._steps:
            raise IndexError("the trial is over: reset() before stepping again")
        cur = self._cur
        b = self._buffers[cur]
        b[2 * self.n:] = force_ad
        np.matmul(self._step_matrix, b, out=self._heads[1 - cur])
        self._cur = 1 - cur
        self.k = k + 1


class MultiNumerical(Protocol):
    """A multi-axis numerical substructure as the loop steps it."""

    k: int

    def reset(self) -> None: ...

    @property
    def z(self) -> np.ndarray: ...

    @property
    def zdot(self) -> np.ndarray: ...

    def values(self) -> tuple[list[float], list[float]]: ...

    @property
    def observed(self) -> np.ndarray: ...

    def step(self, force_ad: Sequence[float] | np.ndarray) -> None: ...

    def save(self) -> tuple:
        """The state now (the step, what the next steps start from), for :meth:`restore`."""
        ...

    def restore(self, saved: tuple) -> None:
        """Back to the state :meth:`save` returned (the loop's steps integrated ahead, undone)."""
        ...


def make_multi_numerical(scenario: MultiAxisScenario, method: str | None = None) -> MultiNumerical:
    """The interface body (:class:`MultiNumericalSubstructure`), or the maRTHS frame less its
    specimen (:class:`~rthshil.model.marthsnumerical.FrameSubstructure`)."""
    if scenario.numerical.model == "frame":
        from .marthsnumerical import FrameSubstructure

        return FrameSubstructure(scenario)
    return MultiNumericalSubstructure(scenario, method)
