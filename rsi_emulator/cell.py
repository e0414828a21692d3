"""The robot cell in software: robot model, transfer delays and the specimen (pure, no I/O).

The controller's correction (mm, Base frame, from the RSI_ON pose) enters the *pre-processing*
delay, the robot model tracks it at 1 kHz, the specimen hangs from the flange, and the flange
pose passes the *post-processing* delay to become ``RIst``. Both delays are the core's
:class:`~rthshil.transfer.TransportDelay` (linear interpolation), so with the ``ideal`` robot a
correction answering datagram n shows in RIst exactly pre + post later. The pre-processing delay
is counted from the datagram the reply answers and includes the protocol's own cycle: it must be
at least one cycle, since the controller can use a reply only at its next cycle.

Robot models: ``kr16`` and ``irb120`` move their flange in 3-D by inverse kinematics
(:class:`~rthshil.robot_arm.ArmActuator`); ``ideal``, ``second-order`` and ``stewart`` are 1-D
models, one per Cartesian axis. Rotational corrections are accepted and monitored by the
controller but the models hold the flange orientation.

The specimen is the core's :class:`~rthshil.specimen.Specimen`; its interface height is
``z0 + (flange Z - start Z)``. Its force is kept as a time history so that a simulated sensor
sampled at any instant gets the force of that instant.
"""

from __future__ import annotations

import math

import numpy as np

from rthshil.scenario import Scenario
from rthshil.specimen import Specimen
from rthshil.transfer import TransportDelay, make_actuator

# Start pose reported by the 1-D models (mm, deg): the KR16 start pose of rthshil.robot_arm.
DEFAULT_START_MM = (1200.0, 0.0, 900.0, 0.0, 180.0, 0.0)


def kuka_abc_deg(rotation: np.ndarray) -> tuple[float, float, float]:
    """KUKA A, B, C (deg): Z-Y-X Euler angles of a rotation matrix."""
    r = rotation
    b = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(math.cos(b)) > 1e-9:
        a = math.atan2(r[1, 0], r[0, 0])
        c = math.atan2(r[2, 1], r[2, 2])
    else:  # gimbal lock: put everything in A
        a, c = math.atan2(-r[0, 1], r[1, 1]), 0.0
    return math.degrees(a), math.degrees(b), math.degrees(c)


class CartesianRobot:
    """A robot model moving its flange by a Cartesian offset from its start pose."""

    def __init__(self, actuator: str, dt: float = 0.001, **options):
        self.name = actuator
        self.dt = dt
        self.arm = None
        if actuator in ("kr16", "irb120"):
            from rthshil.robot_arm import ArmActuator

            self.arm = ArmActuator(actuator, dt, **options)
            p = self.arm.pose_start.translation * 1e3
            self.start_mm = (*p.tolist(), *kuka_abc_deg(self.arm.pose_start.rotation))
        else:
            self.axes = [make_actuator(actuator, dt, **options) for _ in range(3)]
            self.start_mm = DEFAULT_START_MM
        self.reset()

    def reset(self) -> None:
        if self.arm is not None:
            self.arm.reset(0.0)
        else:
            for a in self.axes:
                a.reset(0.0)

    def step(self, offset_mm: tuple[float, float, float]) -> None:
        if self.arm is not None:
            self.arm.step_offset(self.dt, offset_mm[0] * 1e-3, offset_mm[1] * 1e-3, offset_mm[2] * 1e-3)
        else:
            for a, o in zip(self.axes, offset_mm):
                a.step(self.dt, o * 1e-3)

    def offset_mm(self) -> tuple[float, float, float]:
        """Actual flange offset from the start pose (mm)."""
        if self.arm is not None:
            d = (self.arm.flange - self.arm.pose_start.translation) * 1e3
            return float(d[0]), float(d[1]), float(d[2])
        return tuple(a.position * 1e3 for a in self.axes)  # type: ignore[return-value]

    def vertical_velocity(self) -> float:
        return self.arm.velocity if self.arm is not None else self.axes[2].velocity

    def joints_deg(self) -> tuple[float, ...]:
        if self.arm is not None:
            return tuple(np.degrees(self.arm.q).tolist())
        return (0.0,) * 6


class Cell:
    """Robot + delays + specimen, advanced to a time (s since the cell started)."""

    def __init__(self, robot: CartesianRobot, pre_delay_s: float, post_delay_s: float, cycle_s: float,
                 scenario: Scenario | None = None):
        if pre_delay_s < cycle_s - 1e-9:
            raise ValueError(f"the pre-processing delay ({pre_delay_s * 1e3:g} ms) must be at least one "
                             f"cycle ({cycle_s * 1e3:g} ms): the controller uses a reply at its next cycle")
        self.robot = robot
        self.dt = robot.dt
        self.cycle = cycle_s
        self.pre = [TransportDelay(pre_delay_s, 8192) for _ in range(3)]
        self.post = [TransportDelay(post_delay_s, 8192) for _ in range(3)]
        self.specimen = Specimen(scenario) if scenario is not None else None
        self.z0 = scenario.z0 if scenario is not None else 0.0
        self.reset()

    def reset(self) -> None:
        self.robot.reset()
        for d in (*self.pre, *self.post):
            d.reset(0.0)
        for d in self.post:
            d.push(0.0, 0.0)
        self.t = 0.0  # simulated up to here
        self._k = 0
        self.t_last_correction = -math.inf
        if self.specimen is not None:
            self.specimen.reset()
        # F at t = k dt in slot k. The simulated sensor reads it from its own thread while the
        # emulator appends: list appends and index reads are atomic, so no search state is
        # shared between the threads.
        self._forces = [self.specimen.force if self.specimen is not None else 0.0]

    def push_correction(self, t: float, offset_mm: tuple[float, float, float]) -> None:
        """The correction in force for the datagram at time ``t`` (after limits and mode)."""
        for d, v in zip(self.pre, offset_mm):
            d.push(t, v)
        self.t_last_correction = t

    def horizon(self) -> float:
        """How far the cell can be advanced with the corrections known so far."""
        return self.t_last_correction + self.pre[0].tau

    def advance_to(self, t_end: float) -> None:
        """Simulate in 1 ms steps up to ``t_end`` (s), not beyond what the pre-delay allows."""
        t_end = min(t_end, self.horizon())
        robot, spec, dt = self.robot, self.specimen, self.dt
        while self.t + dt <= t_end + 1e-12:
            self._k += 1
            t = self._k * dt
            robot.step(tuple(d.value(t) for d in self.pre))  # type: ignore[arg-type]
            off = robot.offset_mm()
            if spec is not None:
                self._forces.append(spec.step(dt, self.z0 + off[2] * 1e-3, robot.vertical_velocity()))
            for d, v in zip(self.post, off):
                d.push(t, v)
            self.t = t

    def measured_offset_mm(self, t: float) -> tuple[float, float, float]:
        """The post-delayed flange offset (what RIst shows) at time ``t``."""
        return tuple(d.value(t) for d in self.post)  # type: ignore[return-value]

    def force_at(self, t: float) -> float:
        """The specimen's interface force (N) at time ``t``, interpolated between 1 ms steps
        (held beyond what is simulated). Safe to call from another thread."""
        forces = self._forces
        n = len(forces)
        x = t / self.dt
        k = int(x) if x > 0 else 0
        if k >= n - 1:
            return forces[n - 1]
        a = forces[k]
        return a + (forces[k + 1] - a) * (x - k)
