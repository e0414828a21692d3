"""A symmetric 6-6 Stewart platform moving in heave, as the paper's in-house hexapod.

Geometry: every leg joins a base joint and a platform joint whose horizontal distance is
``leg_offset_m``; at the start the platform stands ``nominal_height_m`` above the base joints.
In pure heave all legs are alike: ``L(h) = sqrt(d^2 + h^2)``, ``dL/dh = h / L``.

Each leg is a position servo with velocity feed-forward, the cascaded joint controller of the
paper's platform reduced to its closed loop:

    Ldd = wn^2 (L_ref - L) + 2 zeta wn (Ld_ref - Ld)

with a 30 Hz bandwidth and zeta = 0.7 by default (the legs were identified up to 100 Hz; a
closed loop of some tens of Hz is what such a platform achieves). ``L_ref`` moves linearly over
each 1 ms step; ``Ld_ref`` is its slope, i.e. estimated from the commands. Forward kinematics
takes the heave from the six legs (their mean height, exact when they agree).
"""

from __future__ import annotations

import math

import numpy as np

from .actuators import InterfaceMotion, servo_coefficients


class StewartActuator(InterfaceMotion):
    name = "stewart"

    def __init__(self, dt: float, leg_offset_m: float = 0.25, nominal_height_m: float = 0.55,
                 bandwidth_hz: float = 30.0, damping_ratio: float = 0.7):
        if leg_offset_m <= 0 or nominal_height_m <= 0:
            raise ValueError("leg offset and nominal height must be positive")
        self.dt = dt
        self.d = leg_offset_m
        self.h0 = nominal_height_m
        self._coef = servo_coefficients(2.0 * math.pi * bandwidth_hz, damping_ratio, dt)
        self.reset(0.0)

    def leg_length(self, z: float) -> float:
        """Inverse kinematics: leg length (m) for interface height ``z`` (m)."""
        h = self.h0 + z - self.z0
        return math.sqrt(self.d * self.d + h * h)

    def heave(self, legs: np.ndarray) -> float:
        """Forward kinematics: interface height (m) from the six leg lengths (m)."""
        h = np.sqrt(np.maximum(legs * legs - self.d * self.d, 0.0))
        return self.z0 + float(h.mean()) - self.h0

    def reset(self, z0: float) -> None:
        self.z0 = z0
        l0 = math.sqrt(self.d ** 2 + self.h0 ** 2)
        self.legs = np.full(6, l0)
        self.legs_dot = np.zeros(6)
        self._l_ref = l0
        self._z, self._v = z0, 0.0

    def step(self, dt: float, reference: float) -> None:
        l_ref = self.leg_length(reference)
        ld_ref = (l_ref - self._l_ref) / dt
        (p00, p01, p10, p11), g0, g1, hv, _ = self._coef
        legs, ld, r0 = self.legs, self.legs_dot, self._l_ref
        self.legs = p00 * legs + p01 * ld + g0[0] * r0 + g1[0] * l_ref + hv[0] * ld_ref
        self.legs_dot = p10 * legs + p11 * ld + g0[1] * r0 + g1[1] * l_ref + hv[1] * ld_ref
        self._l_ref = l_ref
        self._z = self.heave(self.legs)
        h = self._z - self.z0 + self.h0
        self._v = float(np.mean(self.legs * self.legs_dot)) / h  # dh/dt = L Ld / h
