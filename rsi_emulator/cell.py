"""The robot cell in software: the core's plant, driven by the controller's corrections (pure).

The cell is :class:`rthshil.plant.Plant` (the same pre-delay, robot, specimen and post-delay
chain as the virtual experiment) with a :class:`~rthshil.plant.CartesianMotion` robot: the
controller's correction (mm, Base frame, from the RSI_ON pose) enters the *pre-processing*
delay, the robot model tracks it at 1 kHz, the specimen hangs from the flange, and the flange
pose passes the *post-processing* delay to become ``RIst``. With the ``ideal`` robot a
correction answering datagram n shows in RIst exactly pre + post later. The pre-processing
delay is counted from the datagram the reply answers and includes the protocol's own cycle:
it must be at least one cycle, since the controller can use a reply only at its next cycle.

Robot models: the arms (``kr16``, ``irb120``) move their flange's whole pose (translation and
the turn A, B, C) by inverse kinematics; the 1-D models (``ideal``, ``second-order``, ``stewart``)
run one per Cartesian axis, three translations and three angles. The specimen sees the flange's
height (the paper's vertical interface).

A multi-axis scenario (:class:`~rthshil.model.multiscenario.MultiAxisScenario`) hangs its
specimen (:mod:`rthshil.model.specimen3d`) from the flange's whole pose: each of the scenario's
axes is the flange's offset on that axis from the start (translations in m, the turn A, B, C in
rad), its velocity the offset's change over the 1 ms step; the force of every axis is kept.

The specimen's force is kept in a bounded :class:`~rthshil.plant.ForceHistory`, so that a
simulated sensor sampled at any recent instant, from its own thread, gets the force of that
instant, and hours of emulation take no more memory than seconds.
"""

from __future__ import annotations

import math

from rthshil.model.multiscenario import MultiAxisScenario
from rthshil.model.scenario import Scenario
from rthshil.model.settings import ControllerImperfections
from rthshil.model.specimen import make_specimen
from rthshil.transfer.flange import FlangeLoad
from rthshil.transfer.plant import CartesianMotion, ForceHistory, JointMotion, Plant

__all__ = ["Cell"]

DEG = math.pi / 180.0


class Cell:
    """Robot + delays + specimen, advanced to a time (s since the cell started)."""

    def __init__(self, robot: CartesianMotion, pre_delay_s: float, post_delay_s: float, cycle_s: float,
                 scenario: Scenario | MultiAxisScenario | None = None, history_s: float = 16.0,
                 controller: ControllerImperfections | None = None):
        if pre_delay_s < cycle_s - 1e-9:
            raise ValueError(f"the pre-processing delay ({pre_delay_s * 1e3:g} ms) must be at least one "
                             f"cycle ({cycle_s * 1e3:g} ms): the controller uses a reply at its next cycle")
        self.robot = robot
        self.dt = robot.dt
        self.cycle = cycle_s
        capacity = max(1024, round(history_s / self.dt))
        self.multi: FlangeLoad | None = None
        if isinstance(scenario, MultiAxisScenario):  # the specimen on the flange's whole pose
            self.multi = FlangeLoad(scenario, self.dt)
            self.axis_forces = [ForceHistory(self.dt, capacity=capacity) for _ in scenario.axes]
            specimen = None
        else:
            if scenario is not None:
                robot.z0 = scenario.z0
            specimen = make_specimen(scenario) if scenario is not None else None
        self.plant = Plant(robot, pre_delay_s, post_delay_s, self.dt, specimen, capacity=8192, controller=controller)
        self.forces = ForceHistory(self.dt, capacity=capacity)
        self.reset()

    def reset(self) -> None:
        self.plant.reset()
        self.t_last_correction = -math.inf
        self.forces.reset(self.plant.force)
        if self.multi is not None:
            self.multi.reset()
            for h, f in zip(self.axis_forces, self.multi.force):
                h.reset(float(f))

    @property
    def t(self) -> float:
        """Simulated up to here (s)."""
        return self.plant.t

    def push_correction(self, t: float, correction: tuple[float, ...]) -> None:
        """The correction in force for the datagram at time ``t`` (after limits and mode): a
        Cartesian offset (mm X Y Z, deg A B C), or with axis corrections six joint offsets (deg)."""
        if isinstance(self.robot, JointMotion):
            self.plant.command(t, [v * DEG for v in correction])
        else:  # X Y Z alone: no turn
            x, y, z, a, b, c = (*correction, 0.0, 0.0, 0.0)[:6] if len(correction) == 3 else correction
            self.plant.command(t, (x * 1e-3, y * 1e-3, z * 1e-3, a * DEG, b * DEG, c * DEG))
        self.t_last_correction = t

    def horizon(self) -> float:
        """How far the cell can be advanced with the corrections known so far."""
        return self.t_last_correction + self.plant.pre_delay_s

    def advance_to(self, t_end: float) -> None:
        """Simulate in 1 ms steps up to ``t_end`` (s), not beyond what the pre-delay allows."""
        t_end = min(t_end, self.horizon())
        plant, dt = self.plant, self.dt
        if self.multi is not None:
            while plant.t + dt <= t_end + 1e-12:
                self._multi_step()
            return
        while plant.t + dt <= t_end + 1e-12:
            self.forces.append(plant.step())

    def _multi_step(self) -> None:
        """One 1 ms step of the robot, then the multi-axis specimen on the flange's new pose."""
        assert self.multi is not None
        self.plant.step()
        for h, f in zip(self.axis_forces, self.multi.step(self.robot)):
            h.append(float(f))

    @property
    def max_offset(self) -> list[float]:
        """A multi-axis cell: the flange's largest actual offset on each of its six axes (m, rad)."""
        return self.multi.max_offset.tolist() if self.multi is not None else [0.0] * 6

    def measured_offset_mm(self, t: float) -> tuple[float, ...]:
        """The post-delayed flange offset (what RIst shows) at time ``t``: X Y Z (mm), the turn
        A B C (deg)."""
        m = self.plant.measured(t)
        return (m[0] * 1e3, m[1] * 1e3, m[2] * 1e3, m[3] / DEG, m[4] / DEG, m[5] / DEG)

    def axis_forces_at(self, t: float) -> list[float]:
        """A multi-axis cell: the specimen's force on each of the scenario's axes at time ``t``
        (N, N m; positive pulling the flange toward negative). Safe to call from another thread."""
        return [h.at(t) for h in self.axis_forces]

    def force_at(self, t: float) -> float:
        """The specimen's interface force (N) at time ``t``, interpolated between 1 ms steps
        (held beyond what is simulated). Safe to call from another thread."""
        return self.forces.at(t)
