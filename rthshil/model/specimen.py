"""The experimental substructure (specimen) the emulated lab puts under the interface (pure).

Three models, chosen by ``[specimen] model`` (:class:`~rthshil.model.scenario.SpecimenSettings`)
and made by :func:`make_specimen`; each is driven by the interface motion ``z'`` and returns the
interface force ``F`` (N, positive pulling the interface down):

* :class:`Specimen` (``contact``, the paper's): a mass on a spring-damper with ground contact;
* :class:`SpringSpecimen` (``spring``): a linear spring-damper-mass fixed to the ground;
* :class:`BilinearSpecimen` (``bilinear``): the same with a yielding, hardening spring.

The paper's specimen: driven by the interface motion ``z'`` (the robot flange), it returns the interface force

    F = k_exp (z' - y - L_E) + d_exp (z'dot - ydot)       (positive pulls the interface down)
    m_exp yddot = F - m_exp g + Fc
    Fc = max(0, kc d + lambda d ddot),  d = max(0, -y),  ddot = -ydot   (Hunt-Crossley, n = 1)

The ground (kc = 1e6 N/m, about 260 Hz with the lower mass) is far stiffer than anything
else in the loop, so one 1 ms RK4 step cannot resolve a contact. :meth:`Specimen.step`
therefore sub-steps: ``substeps`` RK4 sub-steps while the mass is on, or may reach, the
ground within the step, and a single RK4 step in free flight (where the specimen's own
mode, about 24 Hz, is resolved at 1 ms). ``rthshil accuracy`` shows the convergence in the
number of sub-steps; the default 8 (0.125 ms) keeps the force within about 0.01 N of a
converged solution.
"""

from __future__ import annotations

from typing import Protocol

from .scenario import Scenario


class SpecimenModel(Protocol):
    """What the plant reads of a specimen: a pure stepping object, no clock, no I/O."""

    y0: float  # the state reset() starts from (m)

    def reset(self, y: float | None = None, ydot: float = 0.0) -> None:
        """At rest; ``y`` shifts the whole specimen (a start-pose error, a touch-off's start)."""
        ...

    @property
    def force(self) -> float:
        """Interface force F (N) now."""
        ...

    @property
    def in_contact(self) -> bool: ...

    def step(self, dt: float, zp1: float, zpdot1: float) -> float:
        """Advance ``dt`` (s) while the interface moves to ``zp1`` (m) at ``zpdot1`` (m/s); F (N)."""
        ...


class Specimen:
    """Pure stepping object: state ``y`` (m), ``ydot`` (m/s); no clock, no I/O."""

    def __init__(self, scenario: Scenario, substeps: int | None = None):
        s = scenario.specimen
        self.m = s.mass_kg
        self.k = s.stiffness_n_per_m
        self.d = s.damping_n_s_per_m
        self.rest = s.rest_length_m
        self.kc = s.ground_stiffness_n_per_m
        self.lam = s.ground_damping
        self.g = scenario.g
        self.substeps = substeps or scenario.solver.specimen_substeps
        self.y0 = scenario.y0
        self.reset()

    def reset(self, y: float | None = None, ydot: float = 0.0) -> None:
        self.y = self.y0 if y is None else y
        self.ydot = ydot
        self.zp = self.y + self.rest + self.m * self.g / self.k
        self.zpdot = 0.0

    def ground_force(self) -> float:
        """Contact force Fc (N) at the present state."""
        if self.y >= 0.0:
            return 0.0
        return max(0.0, -self.y * (self.kc - self.lam * self.ydot))

    @property
    def force(self) -> float:
        """Interface force F (N) at the present state and interface motion."""
        return self.k * (self.zp - self.y - self.rest) + self.d * (self.zpdot - self.ydot)

    @property
    def in_contact(self) -> bool:
        return self.y < 0.0

    def step(self, dt: float, zp1: float, zpdot1: float) -> float:
        """Advance ``dt`` (s) while the interface moves linearly to ``zp1``/``zpdot1``.

        Returns the interface force F (N) at the end of the step. Classic RK4 with the
        right-hand side (module docstring) written out in floats: it runs up to 32 times per
        1 ms step on the hot path.
        """
        y, v = self.y, self.ydot
        zp0, zpd0 = self.zp, self.zpdot
        near = y < 0.0 or y + 2.0 * dt * min(v, 0.0) - 1e-4 < 0.0
        n = self.substeps if near else 1
        h = dt / n
        h2, h6 = 0.5 * h, h / 6.0
        dz, dzd = (zp1 - zp0) / n, (zpdot1 - zpd0) / n
        k, d, rest, kc, lam, g = self.k, self.d, self.rest, self.kc, self.lam, self.g
        minv = 1.0 / self.m
        za, zda = zp0, zpd0
        for _ in range(n):
            zm, zdm = za + 0.5 * dz, zda + 0.5 * dzd
            zb, zdb = za + dz, zda + dzd
            # k1
            f = k * (za - y - rest) + d * (zda - v)
            if y < 0.0:
                fc = -y * (kc - lam * v)
                f += fc if fc > 0.0 else 0.0
            a1 = f * minv - g
            # k2
            y2, v2 = y + h2 * v, v + h2 * a1
            f = k * (zm - y2 - rest) + d * (zdm - v2)
            if y2 < 0.0:
                fc = -y2 * (kc - lam * v2)
                f += fc if fc > 0.0 else 0.0
            a2 = f * minv - g
            # k3
            y3, v3 = y + h2 * v2, v + h2 * a2
            f = k * (zm - y3 - rest) + d * (zdm - v3)
            if y3 < 0.0:
                fc = -y3 * (kc - lam * v3)
                f += fc if fc > 0.0 else 0.0
            a3 = f * minv - g
            # k4
            y4, v4 = y + h * v3, v + h * a3
            f = k * (zb - y4 - rest) + d * (zdb - v4)
            if y4 < 0.0:
                fc = -y4 * (kc - lam * v4)
                f += fc if fc > 0.0 else 0.0
            a4 = f * minv - g
            y, v = y + h6 * (v + 2.0 * v2 + 2.0 * v3 + v4), v + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            za, zda = zb, zdb
        self.y, self.ydot, self.zp, self.zpdot = y, v, zp1, zpdot1
        return k * (zp1 - y - rest) + d * (zpdot1 - v)


class SpringSpecimen:
    """A structural element fixed to the ground under the interface (``model = "spring"``).

    ``F = r(u) + c u' + m u'' + m g`` with ``u = z' - z'_start``, the interface's displacement
    from where it was at :meth:`reset`. Here ``r(u) = k u``; :class:`BilinearSpecimen` overrides
    :meth:`restoring`. ``u''`` is the interface's acceleration over the step (its velocity's
    change over ``dt``); the mass moves with the interface. The weight ``m g`` is what a tared
    sensor gives back as ``static_interface_force_n``.
    """

    def __init__(self, scenario: Scenario):
        s = scenario.specimen
        self.k = s.stiffness_n_per_m
        self.c = s.damping_n_s_per_m
        self.m = s.mass_kg
        self.weight = s.mass_kg * scenario.g
        self.y0 = scenario.y0
        self.span = scenario.z0 - scenario.y0  # the interface's height above the state y
        self.reset()

    def reset(self, y: float | None = None, ydot: float = 0.0) -> None:
        y = self.y0 if y is None else y
        self.zp = self.zn = y + self.span  # unstressed where it starts
        self.zpdot = 0.0
        self.r = 0.0
        self._f = self.weight

    @property
    def y(self) -> float:
        """Where the interface is, as the contact model's state (m)."""
        return self.zp - self.span

    @property
    def displacement_m(self) -> float:
        return self.zp - self.zn

    @property
    def in_contact(self) -> bool:
        return False

    @property
    def force(self) -> float:
        return self._f

    def restoring(self, u1: float) -> float:
        """The spring's force (N) at displacement ``u1`` (m), its state advanced to there."""
        return self.k * u1

    def step(self, dt: float, zp1: float, zpdot1: float) -> float:
        self.r = self.restoring(zp1 - self.zn)
        acc = (zpdot1 - self.zpdot) / dt
        self.zp, self.zpdot = zp1, zpdot1
        self._f = self.r + self.c * zpdot1 + self.m * acc + self.weight
        return self._f


class BilinearSpecimen(SpringSpecimen):
    """A yielding element (``model = "bilinear"``): elastic ``k`` up to ``yield_force_n``, then
    ``b k`` (``post_yield_ratio``), kinematic hardening: the force stays between the two bounds
    ``b k u +- (1 - b) F_y`` and unloads elastically. This is OpenSees' ``Steel01`` (E0 = k,
    fy = F_y, b) without isotropic hardening, so a numerical model can hold the same element."""

    def __init__(self, scenario: Scenario):
        s = scenario.specimen
        assert s.yield_force_n is not None  # SpecimenSettings checks it for this model
        self.fy, self.b = s.yield_force_n, s.post_yield_ratio
        super().__init__(scenario)

    def restoring(self, u1: float) -> float:
        u0 = self.zp - self.zn
        trial = self.r + self.k * (u1 - u0)
        hard, reach = self.b * self.k * u1, (1.0 - self.b) * self.fy
        return min(max(trial, hard - reach), hard + reach)


def make_specimen(scenario: Scenario, substeps: int | None = None) -> SpecimenModel:
    """The specimen ``scenario.specimen.model`` names."""
    model = scenario.specimen.model
    if model == "spring":
        return SpringSpecimen(scenario)
    if model == "bilinear":
        return BilinearSpecimen(scenario)
    return Specimen(scenario, substeps)
