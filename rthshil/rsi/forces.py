"""The force of each 1 ms step from the sensor's samples, and the rule on their age (no I/O here:
the sensor is a :class:`~rthshil.rsi.forcesource.ForceSource` that never blocks).

Why the PC clock: the sensor's samples carry the PC's monotonic time, and the robot's IPOC clock
is not synchronised with it. The steps of a datagram are therefore placed on the PC clock,
backwards from the datagram's arrival (the PC instant nearest to the robot's measurement, later
by the one-way latency, about 0.1 ms on a direct link): the last step starts ``dt`` before the
arrival. The robot's clock (IPOC) counts the steps, the PC's clock picks their force samples.

Each step takes the newest valid sample at or before its instant. One older than
``stale_after_s`` is counted as stale (the last force is held). When the newest valid force is
older than ``fault_after_s`` the trial is spoiled (:attr:`ForceSteps.spoiled` says why); what
follows from that is the task's rule (:class:`~rthshil.rsi.rths.RthsTask`).
"""

from __future__ import annotations

import math

import numpy as np

from ..base.stats import Histogram
from ..model.rotations import abc_rotation
from .axesforces import AxesForceChannel
from .forcesource import ForceSource
from .settings import ForceChannel


class SensorTurn:
    """The sensor's orientation in the base, from the robot's reported pose (RIst A, B, C, deg) and
    the sensor's mounting in the tool frame; the first one seen is the tare's (the sensor is tared
    at the start pose, before RSI starts). Only kept for a channel with a ``tool``."""

    def __init__(self, channel: ForceChannel | AxesForceChannel, always: bool = False):
        """``always``: kept without a tool too (the sensor's axes then the tool's: a multi-axis
        channel turns the wrench into the Base's axes)."""
        self.tool = channel.tool
        self.always = always
        self._rotation = channel.tool.rotation if channel.tool is not None else np.eye(3)
        self.now: tuple | None = None
        self._last_abc: tuple[float, ...] | None = None
        self._tare = None

    def update(self, pose: tuple[float, ...] | None) -> None:
        if (self.tool is None and not self.always) or pose is None:
            return
        abc = pose[3:6]
        if abc != self._last_abc:
            self._last_abc = abc
            r = abc_rotation(*(math.radians(v) for v in abc)) @ self._rotation  # base <- tool <- sensor
            if self._tare is None:
                self._tare = r
            # with a tool, its affine map at this orientation too: the channels apply it per sample
            self.now = (r, self._tare) + (self.tool.affine(r, self._tare) if self.tool is not None else ())


class ForceSteps:
    """F' (N, positive pulling down) of each integrator step since the last datagram."""

    def __init__(self, sensor: ForceSource, channel: ForceChannel | AxesForceChannel, dt_s: float,
                 steps_per_cycle: int, start_force_n):
        """``channel``: one axis' (its F' a float), or a multi-axis one (:class:`AxesForceChannel`:
        F' per axis, ``start_force_n`` one per axis)."""
        self.sensor = sensor
        self.channel = channel
        self.dt = dt_s
        self.per_cycle = steps_per_cycle
        self.last_force = start_force_n
        self.spoiled: str | None = None  # set when a sample was older than fault_after_s
        self.age = Histogram(100_000)  # age (us) of the force sample each step used (last bin: >= 100 ms)
        self.turn = SensorTurn(channel, always=isinstance(channel, AxesForceChannel))  # updated from each RIst
        self._forces: list = []
        self._ahead: tuple | None = None  # what ahead() worked out for the next datagram

    def ready(self, t_arrival: float) -> bool:
        """The sensor delivers: a valid sample no older than ``stale_after_s`` at ``t_arrival``."""
        s = self.sensor.valid_sample_at(t_arrival)
        return s is not None and t_arrival - s.t <= self.channel.stale_after_s

    def samples(self, cycles: int, t_arrival: float) -> tuple[list, int]:
        """The forces of the ``cycles`` command periods before ``t_arrival`` (a list reused by the
        next call), and how many of them were stale. A step with no valid sample holds the last
        force; the wrenches found are mapped in one call (:meth:`ForceChannel.forces`), unless
        :meth:`ahead` mapped the same samples at the same orientation: its forces are taken."""
        n = cycles * self.per_cycle
        forces = self._forces
        forces.clear()
        fc, dt = self.channel, self.dt
        invalid = 0
        picked: list = []
        for i in range(n):
            t_i = t_arrival - (n - i) * dt
            s = self.sensor.valid_sample_at(t_i)
            age = t_i - s.t if s is not None else math.inf
            self.age.add(round(age * 1e6) if age < 0.1 else 99_999)
            if age > fc.stale_after_s:
                invalid += 1
                if age > fc.fault_after_s and self.spoiled is None:
                    self.spoiled = f"force sensor: no valid force for {age * 1e3:.0f} ms"
            picked.append(s)
        ahead, self._ahead = self._ahead, None
        if (ahead is not None and ahead[1] is self.turn.now and ahead[2] is self.last_force
                and len(ahead[0]) == n and all(a is b for a, b in zip(ahead[0], picked))):
            mapped = ahead[3]
        else:
            mapped = self._mapped(picked)
        if mapped:
            self.last_force = mapped[-1]
        forces.extend(mapped)
        return forces, invalid

    def ahead(self, cycles: int, t_arrival: float) -> list:
        """What :meth:`samples` would give at ``t_arrival`` (a datagram expected then), worked out
        now and counted nothing (no age, no stale sample, no fault): the forces of steps
        integrated ahead (:meth:`~rthshil.control.multiaxis.MultiAxisLoop.advance`). Kept for
        the next :meth:`samples`, which takes them if its own samples are the same ones."""
        n = cycles * self.per_cycle
        picked = [self.sensor.valid_sample_at(t_arrival - (n - i) * self.dt) for i in range(n)]
        mapped = self._mapped(picked)
        self._ahead = (picked, self.turn.now, self.last_force, mapped)
        return mapped

    def _mapped(self, picked: list) -> list:
        """The force of each step from its sample; a step with none holds the force before it
        (the last force for the first steps), so the last step's is the force held next."""
        held = self.last_force
        wrenches = [s.wrench for s in picked if s is not None]
        if not wrenches:
            return [held] * len(picked)
        mapped = self.channel.forces(wrenches, self.turn.now)
        out, j = [], -1
        for s in picked:
            if s is not None:
                j += 1
            out.append(mapped[j] if j >= 0 else held)
        return out
