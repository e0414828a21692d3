"""What the server does in each RSI cycle: ``hold``, ``sine`` and ``rths``.

A task is called once per accepted ``<Rob>`` datagram with the message, the robot's time (s,
from IPOC differences), the number of cycles since the previous datagram (1, or more after a
missed one) and the monotonic arrival time (s). It returns the Cartesian correction
``(X, Y, Z, A, B, C)`` in mm and degrees, measured from the pose where RSI was switched on
(``RSI_ON(#ABSOLUTE)``). The server bounds what it returns before it leaves the PC.

* ``hold``: zero correction, a link check.
* ``sine``: the latency benchmark's 3-D task-space sine, amplitude and frequency per axis,
  faded in and out over ``ramp_s``.
* ``rths``: the hybrid experiment. Per trial: ``settle`` (zero correction, the robot at the start
  pose, its Z taken as the reference), ``trial`` (one period of the scenario through
  :class:`~rthshil.hybrid.HybridLoop`, the force of each 1 kHz step from the sensor's sample of
  that instant), ``return`` (the correction ramped back to zero, and Eq. 1 computed), then the
  next trial, and ``done`` (zero correction).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol

from ..hybrid import HybridLoop
from ..scenario import Scenario
from .codec import RobMessage

log = logging.getLogger("rthshil.task")

ZERO = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class Task(Protocol):
    name: str
    finished: bool
    fault: str | None

    def on_cycle(self, msg: RobMessage, t_robot: float, cycles: int, t_arrival: float) -> tuple[float, ...]: ...

    def on_link_lost(self) -> None: ...

    def summary(self) -> dict: ...


class HoldTask:
    name = "hold"

    def __init__(self, duration_s: float | None = None):
        self.duration = duration_s
        self.finished = False
        self.fault: str | None = None
        self.cycles = 0

    def on_cycle(self, msg, t_robot, cycles, t_arrival):
        self.cycles += 1
        if self.duration is not None and t_robot >= self.duration:
            self.finished = True
        return ZERO

    def on_link_lost(self) -> None:
        pass

    def summary(self) -> dict:
        return {"task": self.name, "cycles": self.cycles}


@dataclass(frozen=True)
class SineSettings:
    """Amplitude (mm) and frequency (Hz) per axis X, Y, Z; faded in and out over ``ramp_s``."""

    amplitude_mm: tuple[float, float, float] = (5.0, 5.0, 5.0)
    frequency_hz: tuple[float, float, float] = (0.5, 0.7, 1.0)
    duration_s: float = 90.0
    ramp_s: float = 1.0


class SineTask:
    name = "sine"

    def __init__(self, settings: SineSettings = SineSettings()):
        self.s = settings
        self.finished = False
        self.fault: str | None = None
        self.commanded: list[tuple[float, float, float, float]] = []  # (t_robot, X, Y, Z) mm
        self.measured: list[tuple[float, float, float, float]] = []  # (t_robot, RIst X, Y, Z) mm

    def command(self, t: float) -> tuple[float, float, float]:
        s = self.s
        if t >= s.duration_s:
            return (0.0, 0.0, 0.0)
        fade = min(1.0, t / s.ramp_s, (s.duration_s - t) / s.ramp_s) if s.ramp_s > 0 else 1.0
        fade = 0.5 - 0.5 * math.cos(math.pi * max(0.0, fade))
        return tuple(a * fade * math.sin(2.0 * math.pi * f * t)  # type: ignore[return-value]
                     for a, f in zip(s.amplitude_mm, s.frequency_hz))

    def on_cycle(self, msg, t_robot, cycles, t_arrival):
        x, y, z = self.command(t_robot)
        self.commanded.append((t_robot, x, y, z))
        pose = msg.pose("RIst")
        if pose is not None:
            self.measured.append((t_robot, pose[0], pose[1], pose[2]))
        if t_robot >= self.s.duration_s:
            self.finished = True
        return (x, y, z, 0.0, 0.0, 0.0)

    def on_link_lost(self) -> None:
        self.fault = "link lost during the sine"

    def summary(self) -> dict:
        return {"task": self.name, "cycles": len(self.commanded), **self.s.__dict__}


@dataclass(frozen=True)
class ForceChannel:
    """How the sensor's wrench becomes the interface force F' (N, positive pulling down).

    ``F' = sign * wrench[component] + offset_n``. Tare the sensor with the specimen hanging
    free and set ``offset_n`` to its weight (m_exp g), or tare with nothing attached.

    Each 1 kHz step takes the newest valid sample at or before its instant. One older than
    ``stale_after_s`` is counted as stale; when the newest valid force is older than
    ``fault_after_s`` the task faults and the robot is stopped.
    """

    component: int = 2
    sign: float = 1.0
    offset_n: float = 0.0
    stale_after_s: float = 0.0025
    fault_after_s: float = 0.05


@dataclass
class RthsTrial:
    trial: int
    e_rms_rel: float
    e_max_m: float
    npc_max_force_n: float
    npc_energy_j: float
    invalid_force_samples: int
    completed: bool


class RthsTask:
    """The hybrid experiment over RSI: trials of ILC + NPC + P, force from a sensor driver.

    ``sensor`` is anything with ``sample_at(t)`` returning a sample with ``wrench`` and
    ``valid`` (an :class:`ftsensor.FTSensor`).
    """

    name = "rths"

    def __init__(self, scenario: Scenario, sensor, trials: int = 20, settle_s: float = 1.0,
                 return_s: float = 2.0, force: ForceChannel = ForceChannel(), command_limit_m: float = 0.05):
        self.scenario = scenario
        self.sensor = sensor
        self.trials = trials
        self.settle_s, self.return_s = settle_s, return_s
        self.force = force
        self.loop = HybridLoop(scenario, command_limit_m=command_limit_m)
        self.dt = scenario.solver.dt_s
        self.per_cycle = scenario.solver.command_every
        self.z0 = self.loop.z0
        self.phase = "settle"
        self.phase_t0: float | None = None
        self.trial = 0
        self.results: list[RthsTrial] = []
        self.finished = False
        self.fault: str | None = None
        self._z_start_mm: float | None = None
        self._last_f = scenario.static_interface_force_n
        self._invalid = 0
        self._corr_z = 0.0
        self._return_from = 0.0
        self._forces: list[float] = []
        self.records = []  # the TrialRecord of every completed trial

    # -- phases --------------------------------------------------------------------------------
    def on_cycle(self, msg: RobMessage, t_robot: float, cycles: int, t_arrival: float) -> tuple[float, ...]:
        if self.phase_t0 is None:
            self.phase_t0 = t_robot
        t = t_robot - self.phase_t0
        pose = msg.pose("RIst")
        if pose is None:
            self.fault = "the robot sends no RIst: the rths task needs the actual pose"
            return self._z_only(self._corr_z)
        if self.phase == "settle":
            self._z_start_mm = pose[2]  # the last settled value is the trial's reference
            if t >= self.settle_s:
                self._begin_trial(t_robot)
            return ZERO
        if self.phase == "trial":
            return self._trial_cycle(pose[2], cycles, t_arrival, t_robot)
        if self.phase == "return":
            frac = min(1.0, t / self.return_s) if self.return_s > 0 else 1.0
            self._corr_z = self._return_from * (0.5 + 0.5 * math.cos(math.pi * frac))
            if frac >= 1.0:
                self._corr_z = 0.0
                if self.trial >= self.trials:
                    self.phase, self.finished = "done", True
                    log.debug("rths: %d trials done", self.trial)
                else:
                    self.phase, self.phase_t0 = "settle", t_robot
            return self._z_only(self._corr_z)
        return ZERO

    def _begin_trial(self, t_robot: float) -> None:
        self.trial += 1
        self.phase, self.phase_t0 = "trial", t_robot
        self._invalid = 0
        self.loop.start_trial()
        log.debug("rths: trial %d starts", self.trial)

    def _trial_cycle(self, z_mm: float, cycles: int, t_arrival: float, t_robot: float) -> tuple[float, ...]:
        loop, dt = self.loop, self.dt
        z_meas = self.z0 + (z_mm - self._z_start_mm) * 1e-3  # type: ignore[operator]
        if loop.record.cycles_done == 0:
            zad = loop.cycle(z_meas, ())
        else:
            n = cycles * self.per_cycle
            forces = self._forces
            forces.clear()
            fc = self.force
            for i in range(n):
                t_i = t_arrival - (n - i) * dt
                s = self.sensor.valid_sample_at(t_i)
                age = t_i - s.t if s is not None else math.inf
                if age > fc.stale_after_s:
                    self._invalid += 1
                    if age > fc.fault_after_s:
                        self.fault = f"force sensor: no valid force for {age * 1e3:.0f} ms"
                if s is not None:
                    self._last_f = fc.sign * s.wrench[fc.component] + fc.offset_n
                forces.append(self._last_f)
            zad = loop.cycle(z_meas, forces)
        self._corr_z = (zad - self.z0) * 1e3
        if loop.finished:
            self._end_trial(t_robot, completed=True)
        return self._z_only(self._corr_z)

    def _end_trial(self, t_robot: float, completed: bool) -> None:
        rec = self.loop.end_trial() if completed else self.loop.record
        self.records.append(rec)
        n = rec.cycles_done
        self.results.append(RthsTrial(
            self.trial, rec.e_rms_rel() if n > 2 else math.nan, rec.e_max() if n else math.nan,
            rec.npc_max_force(), rec.npc_energy(self.dt), self._invalid, completed))
        log.debug("rths: trial %d %s, e_rms_rel %.3e", self.trial, "done" if completed else "aborted",
                 self.results[-1].e_rms_rel)
        self.phase, self.phase_t0 = "return", t_robot
        self._return_from = self._corr_z

    @staticmethod
    def _z_only(z_mm: float) -> tuple[float, ...]:
        return (0.0, 0.0, z_mm, 0.0, 0.0, 0.0)

    def on_link_lost(self) -> None:
        if self.phase == "trial":
            self.fault = f"link lost in trial {self.trial}: trial aborted, not learned from"
            self.loop._open = False
            self.phase = "aborted"

    def summary(self) -> dict:
        return {"task": self.name, "phase": self.phase, "trials": [r.__dict__ for r in self.results]}
