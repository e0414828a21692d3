"""Actuator models of the transfer system: what tracks the delayed command at 1 kHz (pure).

Actuators take the delayed reference position once per integrator step and estimate its
velocity themselves, as a real controller does from the commands it receives. The 1-D models
are here (:class:`IdealActuator`, :class:`SecondOrderActuator`); the arms are
:mod:`rthshil.transfer.arms`, the Stewart platform :mod:`rthshil.transfer.stewart`, and all of
them are registered by name in :mod:`rthshil.transfer.registry`.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from ..model.integrators import LinearStepper


class LimitViolation(RuntimeError):
    """An actuator asked to go where it cannot (no inverse kinematics, a joint limit)."""


class Actuator(Protocol):
    """What the plant (:mod:`rthshil.transfer.plant`: the virtual experiment's and the emulator's)
    needs of an actuator."""

    name: str
    limit_violations: int  # references it could not follow (clipped joints); 0 for the 1-D models

    def reset(self, z0: float) -> None:
        """At rest at interface height ``z0`` (m)."""

    def step(self, dt: float, reference: float) -> None:
        """Track ``reference`` (m, reached linearly over the step) for ``dt`` seconds."""

    @property
    def position(self) -> float: ...

    @property
    def velocity(self) -> float: ...


class InterfaceMotion:
    """Base of the actuators: the interface position ``_z`` (m) and velocity ``_v`` (m/s) they keep."""

    _z: float = 0.0
    _v: float = 0.0
    limit_violations: int = 0

    @property
    def position(self) -> float:
        return self._z

    @property
    def velocity(self) -> float:
        return self._v


class IdealActuator(InterfaceMotion):
    """Follows its reference exactly; the velocity is the reference's slope over the step."""

    name = "ideal"

    def __init__(self) -> None:
        self.reset(0.0)

    def reset(self, z0: float) -> None:
        self._z, self._v = z0, 0.0

    def step(self, dt: float, reference: float) -> None:
        self._v = (reference - self._z) / dt
        self._z = reference


class SecondOrderActuator(InterfaceMotion):
    """Closed-loop position tracking ``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` (optional velocity feed-forward).

    ``z'' = wn^2 (r - z) + 2 zeta wn (ff r' - z')`` with ``r`` linear over each step and
    ``ff`` the velocity feed-forward gain (0: a plain second-order lag). Discretised exactly
    (first-order hold on ``r``). The defaults, 20 Hz and zeta = 0.7 without feed-forward,
    give a low-frequency lag of 2 zeta / wn = 11 ms, the order of an industrial robot's
    position loop.
    """

    name = "second-order"

    def __init__(self, natural_frequency_hz: float = 20.0, damping_ratio: float = 0.7,
                 velocity_feedforward: float = 0.0, dt: float = 0.001):
        if natural_frequency_hz <= 0 or damping_ratio <= 0:
            raise ValueError("natural frequency and damping ratio must be positive")
        self.wn = 2.0 * math.pi * natural_frequency_hz
        self.zeta = damping_ratio
        self.ff = velocity_feedforward
        self.dt = dt
        wn, ze = self.wn, self.zeta
        a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * ze * wn]])
        # Inputs r and r' = (r1 - r0)/dt; both enter as a prescribed first-order-hold input.
        bp = np.array([[0.0], [wn * wn]])
        bh = np.array([[0.0], [2.0 * ze * wn * velocity_feedforward]])
        st = LinearStepper(a, bp, bh, dt, "exact")
        # plain floats: numpy scalars here would make every step of the chain (actuator,
        # specimen, NPC, numerical model) do numpy-scalar arithmetic, same bits but slower
        (p00, p01), (p10, p11) = st.phi.tolist()
        self._phi = (p00, p01, p10, p11)
        self._g0 = tuple(st.g[0][:, 0].tolist())
        self._g1 = tuple(st.g[1][:, 0].tolist())
        self._gv = tuple(st.h_held[:, 0].tolist())
        self.reset(0.0)

    def reset(self, z0: float) -> None:
        self._z, self._v, self._r = z0, 0.0, z0

    def step(self, dt: float, reference: float) -> None:
        if abs(dt - self.dt) > 1e-12:
            raise ValueError(f"this actuator was discretised for dt = {self.dt} s")
        r0, r1 = self._r, reference
        rdot = (r1 - r0) / dt
        p00, p01, p10, p11 = self._phi
        z, v = self._z, self._v
        self._z = p00 * z + p01 * v + self._g0[0] * r0 + self._g1[0] * r1 + self._gv[0] * rdot
        self._v = p10 * z + p11 * v + self._g0[1] * r0 + self._g1[1] * r1 + self._gv[1] * rdot
        self._r = r1


def servo_coefficients(wn: float, zeta: float, dt: float):
    """Exact step of ``qdd = qdd_ref + wn^2 (q_ref - q) + 2 zeta wn (qd_ref - qd)``.

    ``q_ref`` moves linearly over the step (first-order hold), ``qd_ref`` and ``qdd_ref`` are
    held. Same for every joint, so the scalars apply to all six at once.
    """
    st = LinearStepper(np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]]), np.array([[0.0], [wn * wn]]),
                       np.array([[0.0, 0.0], [2.0 * zeta * wn, 1.0]]), dt, "exact")
    phi = tuple(st.phi.ravel())
    return phi, st.g[0][:, 0], st.g[1][:, 0], st.h_held[:, 0], st.h_held[:, 1]
