"""The simulated plant: pre-processing delay, robot, specimen, post-processing delay (pure).

One chain, used by the virtual experiment (:mod:`rthshil.virtual`) and by the KR C4 emulator's
cell (:mod:`rsi_emulator.cell`), so the physics of both is one piece of code:

    command --[pre-delay]--> motion (actuator or arm, 1 kHz) --> specimen
                                      |
                                      +--[post-delay]--> measured position

* :class:`VerticalMotion`: one axis, the interface height (m) itself, moved by any actuator
  of the registry (:mod:`rthshil.actuators`). The virtual experiment's plant.
* :class:`CartesianMotion`: a flange moved by an offset (m, Base frame) from its start pose in
  X, Y, Z: an arm by inverse kinematics, or one 1-D actuator per axis. The emulator's robot.

The specimen hangs from the interface; its height is the motion's :attr:`interface_height_m`.
Both delays are :class:`~rthshil.transfer.TransportDelay` (linear interpolation). No clock,
no I/O: :meth:`Plant.step` advances 1 ms when called.

:class:`ForceHistory` keeps the specimen's force of the last seconds in a fixed ring, so that
a simulated sensor polled from another thread reads the force of any recent instant while the
memory stays bounded over any length of run.
"""

from __future__ import annotations

import math
from typing import Any, Protocol, Sequence

import numpy as np

from ..model.rotations import abc_rotation, kuka_abc_deg
from ..model.settings import ControllerImperfections
from ..model.specimen import SpecimenModel
from .delays import TransportDelay
from .krc4 import VaryingDelay
from .registry import actuator_kind, make_actuator

# Start pose reported by the 1-D models (mm, deg): the KR16 start pose of rthshil.robot_arm.
DEFAULT_START_MM = (1200.0, 0.0, 900.0, 0.0, 180.0, 0.0)


class Motion(Protocol):
    """What moves the specimen: ``axes`` references in (``rest`` at the start), positions out (m)."""

    axes: int
    rest: tuple[float, ...]

    def reset(self) -> None: ...

    def step(self, dt: float, reference: Sequence[float]) -> None: ...

    def positions(self) -> tuple[float, ...]: ...

    @property
    def interface_height_m(self) -> float: ...

    @property
    def interface_velocity(self) -> float: ...

    @property
    def limit_violations(self) -> int:
        """References the robot could not follow (clipped joints)."""
        ...


def _options(name: str, options: dict[str, Any], command_steps: int | None) -> dict[str, Any]:
    """An arm's options with the command period (its window for the reference velocities)."""
    if command_steps is not None and actuator_kind(name).arm:
        return {"command_steps": command_steps, **options}
    return dict(options)


class VerticalMotion:
    """One actuator moving the interface height (m, absolute); starts at rest at ``z0``."""

    axes = 1

    def __init__(self, actuator: str, dt: float, z0: float, options: dict[str, Any] | None = None,
                 command_steps: int | None = None):
        self.name = actuator
        self.actuator = make_actuator(actuator, dt, **_options(actuator, options or {}, command_steps))
        self.z0 = z0
        self.rest = (z0,)
        self.reset()

    def reset(self, offset_m: float = 0.0) -> None:
        """At rest at ``z0``, or ``offset_m`` from it (a touch-off's corrected start)."""
        self.rest = (self.z0 + offset_m,) if offset_m else (self.z0,)
        self.actuator.reset(self.rest[0])

    def step(self, dt: float, reference: Sequence[float]) -> None:
        self.actuator.step(dt, reference[0])

    def positions(self) -> tuple[float, ...]:
        return (self.actuator.position,)

    @property
    def interface_height_m(self) -> float:
        return self.actuator.position

    @property
    def interface_velocity(self) -> float:
        return self.actuator.velocity

    @property
    def limit_violations(self) -> int:
        return self.actuator.limit_violations


class CartesianMotion:
    """A flange moved by a Cartesian offset from its start pose; the interface hangs from it.

    Six references: the translation (m, Base frame) and the turn A, B, C (rad, KUKA's Z-Y-X angles
    of a rotation about the Base's axes at the flange: the target orientation is
    ``abc_rotation(a, b, c) @ R_start``), what RKorr carries. Arms move their flange by inverse
    kinematics of the whole pose (:class:`~rthshil.transfer.arms.ArmActuator`); the 1-D models run
    one per axis (three translations, three angles). ``start_mm`` is the start pose as the
    controller reports it (mm, deg), ``z0`` the interface height (m) at the start. The positions
    are the six offsets the flange has actually moved.
    """

    axes = 6

    def __init__(self, actuator: str, dt: float = 0.001, z0: float = 0.0, options: dict[str, Any] | None = None,
                 command_steps: int | None = None):
        self.name = actuator
        self.dt = dt
        self.z0 = z0
        opts = _options(actuator, options or {}, command_steps)
        self.arm = None
        if actuator_kind(actuator).arm:
            self.arm = make_actuator(actuator, dt, **opts)
            p = self.arm.pose_start.translation * 1e3
            self.start_mm = (*p.tolist(), *kuka_abc_deg(self.arm.pose_start.rotation))
        else:
            self.axes_models = [make_actuator(actuator, dt, **opts) for _ in range(6)]
            self.start_mm = DEFAULT_START_MM
        self.r_start = abc_rotation(*(math.radians(v) for v in self.start_mm[3:]))
        self.rest = (0.0,) * self.axes
        self.reset()

    def reset(self) -> None:
        self.turned = False  # a turn (A, B, C) was asked since the reset
        if self.arm is not None:
            self.arm.reset(0.0)
        else:
            for a in self.axes_models:
                a.reset(0.0)

    def step(self, dt: float, reference: Sequence[float]) -> None:
        if self.arm is not None:
            a, b, c = reference[3], reference[4], reference[5]
            turn = None  # the start's orientation, held
            if a or b or c:
                turn = abc_rotation(a, b, c)
                self.turned = True
            self.arm.step_offset(dt, reference[0], reference[1], reference[2], turn)
        else:
            models = self.axes_models
            for i in range(3):
                models[i].step(dt, reference[i])
            if self.turned or reference[3] or reference[4] or reference[5]:  # the angles' models once asked
                self.turned = True
                for i in range(3, 6):
                    models[i].step(dt, reference[i])

    def positions(self) -> tuple[float, ...]:
        """Actual flange offset from the start pose: translation (m), turn A, B, C (rad)."""
        if self.arm is not None:
            arm = self.arm
            d = arm.flange - arm.pose_start.translation
            if not self.turned:  # never asked to turn: the orientation held (as the 1 kHz step costs less)
                return float(d[0]), float(d[1]), float(d[2]), 0.0, 0.0, 0.0
            turn = arm.flange_rotation @ arm.pose_start.rotation.T
            a, b, c = (math.radians(v) for v in kuka_abc_deg(turn))
            return float(d[0]), float(d[1]), float(d[2]), a, b, c
        return tuple(a.position for a in self.axes_models)

    def velocities(self) -> list[float]:
        """The flange's velocity on its six axes: translation (m/s), and the rates of A, B, C
        (rad/s: the angular velocity about the Base's z, y, x, as small turns add)."""
        if self.arm is not None:
            v = self.arm.flange_velocity
            x, y, z = v.linear.tolist()
            wx, wy, wz = v.angular.tolist()
            return [x, y, z, wz, wy, wx]
        return [m.velocity for m in self.axes_models]

    def actual_turn(self) -> tuple[float, float, float]:
        """The flange's actual turn from its start orientation, A, B, C (rad; KUKA's angles about
        the Base's axes), whether a turn was asked or not (an arm holding its orientation by
        inverse kinematics holds it only so well)."""
        if self.arm is not None:
            turn = self.arm.flange_rotation @ self.arm.pose_start.rotation.T
            a, b, c = (math.radians(v) for v in kuka_abc_deg(turn))
            return a, b, c
        return self.axes_models[3].position, self.axes_models[4].position, self.axes_models[5].position

    @property
    def interface_height_m(self) -> float:
        if self.arm is not None:
            return self.z0 + float(self.arm.flange[2] - self.arm.pose_start.translation[2])
        return self.z0 + self.axes_models[2].position

    @property
    def interface_velocity(self) -> float:
        return self.arm.velocity if self.arm is not None else self.axes_models[2].velocity

    def orientation(self) -> np.ndarray:
        """The flange's actual orientation in the base (3 x 3)."""
        if self.arm is not None:
            return self.arm.flange_rotation
        a, b, c = (m.position for m in self.axes_models[3:6])
        return abc_rotation(a, b, c) @ self.r_start

    def joints_deg(self) -> tuple[float, ...]:
        if self.arm is not None:
            return tuple(np.degrees(self.arm.q).tolist())
        return (0.0,) * 6

    @property
    def limit_violations(self) -> int:
        if self.arm is not None:
            return self.arm.limit_violations
        return sum(a.limit_violations for a in self.axes_models)


class JointMotion(CartesianMotion):
    """An arm moved by joint offsets (rad) from its start pose: what axis corrections (``AK``) do.

    The references are six joint offsets; the positions, as for :class:`CartesianMotion`, the
    flange offset (m) that forward kinematics gives, from which RIst and the specimen follow.
    The joint limits clip (counted); the motion model tracks the joints directly.
    """

    axes = 6

    def __init__(self, actuator: str, dt: float = 0.001, z0: float = 0.0, options: dict[str, Any] | None = None,
                 command_steps: int | None = None):
        if not actuator_kind(actuator).arm:
            raise ValueError(f"axis corrections move joints: '{actuator}' has none (use an arm: kr16, irb120)")
        super().__init__(actuator, dt, z0, options, command_steps)

    def step(self, dt: float, reference: Sequence[float]) -> None:
        self.arm.step_joints(dt, self.arm.q_start + np.asarray(reference, dtype=float))  # type: ignore[union-attr]


class Plant:
    """Pre-delay, motion, specimen and post-delay, advanced 1 ms per :meth:`step`.

    ``t`` is the plant's own time (s, from its reset). A command pushed at ``t_c`` reaches the
    motion ``pre_delay_s`` later, linearly interpolated between commands; the positions pass
    the post-delay on their way to :meth:`measured`. Before any command the motion holds its
    start. ``specimen`` may be None (a robot with nothing attached). ``controller``: the KR C4's
    imperfections (:mod:`rthshil.krc4`) that act here, a pre-processing delay that varies per
    command and a start-pose error the specimen sees but the reported positions do not.
    """

    def __init__(self, motion: Motion, pre_delay_s: float, post_delay_s: float, dt: float,
                 specimen: SpecimenModel | None = None, capacity: int = 4096,
                 controller: ControllerImperfections | None = None):
        self.motion = motion
        self.dt = dt
        self.specimen = specimen
        self.controller = controller or ControllerImperfections()
        c = self.controller
        if c.varies_delay:  # one draw per command for all axes: each axis' generator has the same seed
            seed = np.random.SeedSequence(c.seed).spawn(1)[0]
            self.pre = [VaryingDelay(pre_delay_s, c, np.random.default_rng(seed), capacity)
                        for _ in range(motion.axes)]
        else:
            self.pre = [TransportDelay(pre_delay_s, capacity) for _ in range(motion.axes)]
        self.start_error = c.start_pose_error_m  # the specimen hangs this much higher than the PC thinks
        self.post = [TransportDelay(post_delay_s, capacity) for _ in range(len(motion.positions()))]
        # one vertical axis (the virtual experiment): the same arithmetic without the per-axis
        # lists, a third of the cost of a 1 kHz step of the cheap actuators
        self._vertical = (motion.actuator, self.pre[0], self.post[0]) if isinstance(motion, VerticalMotion) else None
        self.reset()

    @property
    def pre_delay_s(self) -> float:
        """The shortest pre-processing delay (s): how far the plant can run ahead of its commands."""
        return self.pre[0].earliest_s

    def reset(self, offset_m: float = 0.0) -> None:
        """Everything at rest at the start (``offset_m`` from it: a touch-off's corrected start, for
        the one vertical axis of the virtual experiment); time 0."""
        if offset_m:
            if not isinstance(self.motion, VerticalMotion):
                raise ValueError("a start offset is for the one vertical axis of the virtual experiment")
            self.motion.reset(offset_m)
        else:
            self.motion.reset()
        for d, x in zip(self.pre, self.motion.rest):
            d.reset(x)
        for d, x in zip(self.post, self.motion.positions()):
            d.reset(x)
            d.push(0.0, x)
        if self.specimen is not None:  # hanging at rest from the interface
            self.specimen.reset(self.specimen.y0 + self.start_error + offset_m)
        self.k = 0
        self.t = 0.0

    def command(self, t: float, reference: Sequence[float]) -> None:
        """The command (m per axis) that holds from time ``t`` (s) on, before the pre-delay."""
        for d, x in zip(self.pre, reference):
            d.push(t, x)

    @property
    def force(self) -> float:
        """The specimen's interface force now (N, positive pulling the interface down)."""
        return self.specimen.force if self.specimen is not None else 0.0

    def step(self) -> float:
        """Advance 1 ms; returns the specimen's force at the new time (N)."""
        self.k += 1
        t = self.k * self.dt
        dt = self.dt
        if self._vertical is not None:
            act, pre, post = self._vertical
            act.step(dt, pre.value(t))
            z = act.position
            f = self.specimen.step(dt, z + self.start_error, act.velocity) if self.specimen is not None else 0.0
            post.push(t, z)
            self.t = t
            return f
        motion = self.motion
        motion.step(dt, [d.value(t) for d in self.pre])
        f = 0.0
        if self.specimen is not None:
            f = self.specimen.step(dt, motion.interface_height_m + self.start_error, motion.interface_velocity)
        for d, x in zip(self.post, motion.positions()):
            d.push(t, x)
        self.t = t
        return f

    def measured(self, t: float) -> tuple[float, ...]:
        """The post-delayed positions (m per axis) at time ``t``."""
        return tuple(d.value(t) for d in self.post)


class ForceHistory:
    """The force (N) at t = k dt for the last ``capacity`` steps, safe to read from another thread.

    The writer stores a slot and then publishes the count; a reader takes the count first and
    reads only slots the writer cannot be overwriting (at most ``capacity - margin`` back).
    Reads older than that return the oldest kept value.
    """

    def __init__(self, dt: float, capacity: int = 16384, margin: int = 64):
        self.dt = dt
        self._cap = capacity
        self._margin = margin
        self._x = [0.0] * capacity
        self._n = 0

    def reset(self, f0: float) -> None:
        self._n = 0
        self.append(f0)

    def append(self, f: float) -> None:
        self._x[self._n % self._cap] = f
        self._n += 1

    def __len__(self) -> int:
        return min(self._n, self._cap)

    @property
    def appended(self) -> int:
        """Force values appended since the reset (the newest is at ``(appended - 1) dt``)."""
        return self._n

    def at(self, t: float) -> float:
        """The force at time ``t`` (s), linear between steps, held beyond the newest. A reader
        held off the interpreter while the writer laps the slots it read (more than ``margin``
        steps) reads again: it never returns a slot written over."""
        xs, cap, margin = self._x, self._cap, self._margin
        x = t / self.dt
        while True:
            n = self._n
            if n == 0:
                return 0.0
            oldest = max(0, n - cap + margin)
            k = int(x) if x > 0 else 0
            if k >= n - 1:
                k = n - 1
                v = xs[k % cap]
            elif k < oldest:
                k = oldest
                v = xs[k % cap]
            else:
                a = xs[k % cap]
                v = a + (xs[(k + 1) % cap] - a) * (x - k)
            if k + cap > self._n:  # the writer has not begun to write over the oldest slot read
                return v
