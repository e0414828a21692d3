"""The specimens of a multi-axis scenario (pure stepping objects, no clock, no I/O).

* :class:`ContactSpecimen3D`: the paper's specimen in three dimensions. Its mass hangs from the
  interface on an isotropic spring and damper (the paper's ``k_exp``, ``d_exp``, rest length
  along z) above a frictionless ground (Hunt-Crossley along z, as in one axis). Isotropic and
  frictionless, the axes do not couple inside the specimen: z is exactly the one-axis specimen
  (:class:`~rthshil.model.specimen.Specimen`, the same object), x and y are the mass on the
  spring and damper (RK4 over the step, the interface moving linearly through it).
* :class:`CoupledAxesSpecimen`: the coupled linear specimen (:mod:`rthshil.model.coupled`) over
  the axes' motion from the start.

Both take the interface's position and velocity per axis and return the interface force per
axis (N, N m), positive pulling the interface toward negative (along z: the weight the
interface carries).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Protocol

import numpy as np

from .coupled import CoupledSpecimen
from .multiscenario import MultiAxisScenario
from .scenario import Scenario
from .specimen import Specimen


class MultiAxisSpecimen(Protocol):
    axes: tuple[str, ...]

    def reset(self, start: np.ndarray) -> None:
        """At rest, hanging from the interface at ``start`` (m, rad per axis)."""
        ...

    @property
    def force(self) -> np.ndarray:
        """The interface force per axis now."""
        ...

    def step(self, dt: float, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Advance ``dt`` while the interface moves to ``position``/``velocity``; the force there."""
        ...


class HangingMass:
    """One lateral axis of the 3-D contact specimen: the mass on its spring and damper (m, m/s)."""

    def __init__(self, mass_kg: float, stiffness_n_per_m: float, damping_n_s_per_m: float, substeps: int = 1):
        self.m, self.k, self.d = mass_kg, stiffness_n_per_m, damping_n_s_per_m
        self.substeps = substeps
        self.reset(0.0)

    def reset(self, x: float) -> None:
        self.y, self.v, self.p, self.pv = x, 0.0, x, 0.0

    @property
    def force(self) -> float:
        return self.k * (self.p - self.y) + self.d * (self.pv - self.v)

    def step(self, dt: float, p1: float, pv1: float) -> float:
        n = self.substeps
        h = dt / n
        k, d, minv = self.k, self.d, 1.0 / self.m
        y, v = self.y, self.v
        dp, dpv = (p1 - self.p) / n, (pv1 - self.pv) / n
        pa, pva = self.p, self.pv
        for _ in range(n):
            pm, pvm, pb, pvb = pa + 0.5 * dp, pva + 0.5 * dpv, pa + dp, pva + dpv
            a1 = (k * (pa - y) + d * (pva - v)) * minv
            y2, v2 = y + 0.5 * h * v, v + 0.5 * h * a1
            a2 = (k * (pm - y2) + d * (pvm - v2)) * minv
            y3, v3 = y + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = (k * (pm - y3) + d * (pvm - v3)) * minv
            y4, v4 = y + h * v3, v + h * a3
            a4 = (k * (pb - y4) + d * (pvb - v4)) * minv
            y, v = y + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4), v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
            pa, pva = pb, pvb
        self.y, self.v, self.p, self.pv = y, v, p1, pv1
        return self.force


class ContactSpecimen3D:
    """The paper's specimen in x, y, z (see the module's docstring)."""

    def __init__(self, scenario: MultiAxisScenario):
        self.axes = scenario.axes
        s = scenario.specimen.contact
        one_axis = Scenario(name=scenario.name, g=scenario.g, specimen=replace(s, model="contact"),
                            solver=scenario.solver)
        self.vertical = Specimen(one_axis)
        self.iz = self.axes.index("z")
        self.lateral = {i: HangingMass(s.mass_kg, s.stiffness_n_per_m, s.damping_n_s_per_m)
                        for i, a in enumerate(self.axes) if a != "z"}
        self._force = np.zeros(len(self.axes))
        self.reset(scenario.z0)

    def reset(self, start: np.ndarray) -> None:
        v = self.vertical
        s_z = float(start[self.iz])
        v.reset(s_z - v.rest - v.m * v.g / v.k)
        for i, axis in self.lateral.items():
            axis.reset(float(start[i]))
        self._force = np.zeros(len(self.axes))
        self._force[self.iz] = v.force

    @property
    def in_contact(self) -> bool:
        return self.vertical.in_contact

    @property
    def force(self) -> np.ndarray:
        return self._force.copy()

    def step(self, dt: float, position, velocity) -> np.ndarray:
        f = self._force
        iz = self.iz
        f[iz] = self.vertical.step(dt, float(position[iz]), float(velocity[iz]))
        for i, axis in self.lateral.items():
            f[i] = axis.step(dt, float(position[i]), float(velocity[i]))
        return f.copy()


class CoupledAxesSpecimen:
    """The coupled linear specimen, driven by the axes' motion from where the trial started."""

    def __init__(self, scenario: MultiAxisScenario):
        assert scenario.specimen.coupled is not None
        self.axes = scenario.axes
        self.inner = CoupledSpecimen(scenario.specimen.coupled)
        self.static = scenario.static_interface_force_n
        self.start = scenario.z0.copy()

    def reset(self, start: np.ndarray) -> None:
        self.start = np.asarray(start, dtype=float).copy()
        self.inner.reset()

    @property
    def force(self) -> np.ndarray:
        return self.inner.f + self.static

    def step(self, dt: float, position, velocity) -> np.ndarray:
        return self.inner.step(dt, np.asarray(position) - self.start, velocity) + self.static


def make_multi_specimen(scenario: MultiAxisScenario) -> MultiAxisSpecimen:
    if scenario.specimen.model == "coupled":
        return CoupledAxesSpecimen(scenario)
    return ContactSpecimen3D(scenario)
