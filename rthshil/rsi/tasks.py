"""What the server does in each RSI cycle: ``hold``, ``sine`` and ``rths``.

A task is called once per accepted ``<Rob>`` datagram with the message, the robot's time (s,
from IPOC differences), the number of cycles since the previous datagram (1, or more after a
missed one) and the monotonic arrival time (s). It returns the Cartesian correction
``(X, Y, Z, A, B, C)`` in mm and degrees, measured from the pose where RSI was switched on
(``RSI_ON(#ABSOLUTE)``). The server bounds what it returns before it leaves the PC.

* ``hold``: zero correction, a link check.
* ``sine``: the latency benchmark's 3-D task-space sine, amplitude and frequency per axis,
  faded in and out over ``ramp_s``.
* ``rths``: the hybrid experiment, the core's :class:`~rthshil.trials.TrialDriver` (the same as
  the virtual experiment's): per trial ``settle`` (zero correction, the robot at rest at the
  start pose), ``trial`` (one period of the scenario through the hybrid loop, the robot's Z at
  the trial's first cycle taken as the start, the force of each 1 ms step from the sensor's
  sample of that instant), ``return`` (the correction ramped back to zero; Eq. 1 was applied
  at the trial's end), then the next trial, and ``done`` (zero correction). The command
  period is the robot's cycle: 4 integrator steps per datagram at 4 ms, 12 at 12 ms.

Each task also gives the record row of its last cycle (:meth:`record_row`), which the server
puts into its ring for the recorder and other listeners.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol

from ..config import ConfigError
from ..forcesource import ForceSource
from ..hybrid import HybridLoop
from ..scenario import Scenario, at_command_period
from ..stats import Histogram
from ..trials import PHASE_CODES, TrialDriver, TrialResult
from .codec import RobMessage
from .cycle import DEFAULT_CYCLE_S

JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")

log = logging.getLogger("rthshil.task")

ZERO = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
NAN = math.nan
# (phase, trial, k, z, zad, z_meas, f_meas, f_damping) of a cycle outside any trial
NO_ROW = (NAN, 0, -1, NAN, NAN, NAN, NAN, NAN)


class Task(Protocol):
    name: str
    finished: bool
    fault: str | None

    def on_cycle(self, msg: RobMessage, t_robot: float, cycles: int, t_arrival: float) -> tuple[float, ...]: ...

    def on_link_lost(self) -> None: ...

    def record_row(self) -> tuple[float, ...]:
        """``(phase, trial, k, z_m, zad_m, z_meas_m, f_meas_n, f_damping_n)`` of the last cycle."""
        ...

    def on_rejected_measurement(self, reason: str) -> None:
        """The server rejected a datagram of the robot's as implausible (its pose or correction)."""
        ...

    def summary(self) -> dict: ...


class HoldTask:
    name = "hold"
    needs: tuple[str, ...] = ()  # RECEIVE tags the task cannot work without (zero needs none)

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

    def record_row(self) -> tuple[float, ...]:
        return NO_ROW

    def on_rejected_measurement(self, reason: str) -> None:
        pass

    def summary(self) -> dict:
        return {"task": self.name, "cycles": self.cycles}


@dataclass(frozen=True)
class SineSettings:
    """Amplitude (mm) and frequency (Hz) per axis X, Y, Z; faded in and out over ``ramp_s``.

    With ``axes`` (``["A1"]``, ...) the sine runs in joint space instead, through axis
    corrections (``AK``): ``amplitude_deg`` at ``axis_frequency_hz`` on each axis named.
    """

    amplitude_mm: tuple[float, float, float] = (5.0, 5.0, 5.0)
    frequency_hz: tuple[float, float, float] = (0.5, 0.7, 1.0)
    duration_s: float = 90.0
    ramp_s: float = 1.0
    axes: tuple[str, ...] = ()
    amplitude_deg: float = 1.0
    axis_frequency_hz: float = 0.5

    def __post_init__(self) -> None:
        bad = [a for a in self.axes if a not in JOINTS]
        if bad:
            raise ConfigError(f"sine.axes: {', '.join(bad)} (axes are {', '.join(JOINTS)})")
        if not self.duration_s > 0 or self.ramp_s < 0:
            raise ConfigError("sine.duration_s must be positive and sine.ramp_s zero or more")


class SineTask:
    name = "sine"

    def __init__(self, settings: SineSettings = SineSettings()):
        self.s = settings
        self.space = "axis" if settings.axes else "cartesian"
        if settings.axes:
            self.needs = tuple(f"AK.{a}" for a in settings.axes)
            self._joint = [a in settings.axes for a in JOINTS]
        else:
            self.needs = tuple(f"RKorr.{a}" for a, amp in zip("XYZ", settings.amplitude_mm) if amp)
        self.measured_axes: list[tuple[float, ...]] = []  # (t_robot, AIPos A1..A6) deg, joint space
        self.finished = False
        self.fault: str | None = None
        self.commanded: list[tuple[float, float, float, float]] = []  # (t_robot, X, Y, Z) mm
        self.measured: list[tuple[float, float, float, float]] = []  # (t_robot, RIst X, Y, Z) mm
        self.rejected_measurements = 0

    def command(self, t: float) -> tuple[float, float, float]:
        s = self.s
        if t >= s.duration_s:
            return (0.0, 0.0, 0.0)
        fade = min(1.0, t / s.ramp_s, (s.duration_s - t) / s.ramp_s) if s.ramp_s > 0 else 1.0
        fade = 0.5 - 0.5 * math.cos(math.pi * max(0.0, fade))
        return tuple(a * fade * math.sin(2.0 * math.pi * f * t)  # type: ignore[return-value]
                     for a, f in zip(s.amplitude_mm, s.frequency_hz))

    def _fade(self, t: float) -> float:
        s = self.s
        fade = min(1.0, t / s.ramp_s, (s.duration_s - t) / s.ramp_s) if s.ramp_s > 0 else 1.0
        return 0.5 - 0.5 * math.cos(math.pi * max(0.0, fade))

    def command_axes(self, t: float) -> tuple[float, ...]:
        """The joint-space sine (deg, A1..A6) at robot time ``t``."""
        s = self.s
        if t >= s.duration_s:
            return (0.0,) * 6
        v = s.amplitude_deg * self._fade(t) * math.sin(2.0 * math.pi * s.axis_frequency_hz * t)
        return tuple(v if on else 0.0 for on in self._joint)

    def on_cycle(self, msg, t_robot, cycles, t_arrival):
        if self.space == "axis":
            corr = self.command_axes(t_robot)
            self.commanded.append((t_robot, *corr))
            joints = msg.pose("AIPos")
            if joints is not None:
                self.measured_axes.append((t_robot, *joints))
            if t_robot >= self.s.duration_s:
                self.finished = True
            return corr
        x, y, z = self.command(t_robot)
        self.commanded.append((t_robot, x, y, z))
        pose = msg.pose("RIst")
        if pose is not None:
            self.measured.append((t_robot, pose[0], pose[1], pose[2]))
        if t_robot >= self.s.duration_s:
            self.finished = True
        return (x, y, z, 0.0, 0.0, 0.0)

    def on_link_lost(self) -> None:
        if not self.finished:
            self.fault = "link lost during the sine"

    def record_row(self) -> tuple[float, ...]:
        return NO_ROW

    def on_rejected_measurement(self, reason: str) -> None:
        self.rejected_measurements += 1  # not in the record: the delay fit never sees it

    def summary(self) -> dict:
        return {"task": self.name, "cycles": len(self.commanded), "fault": self.fault,
                "rejected_measurements": self.rejected_measurements, **self.s.__dict__}


@dataclass(frozen=True)
class ForceChannel:
    """How the sensor's wrench becomes the interface force F' (N, positive pulling down).

    ``F' = sign * wrench[component] + offset_n``. Tare the sensor with the specimen hanging
    free and set ``offset_n`` to its weight (m_exp g), or tare with nothing attached.

    Each 1 kHz step takes the newest valid sample at or before its instant. One older than
    ``stale_after_s`` is counted as stale (the last force is held). When the newest valid force
    is older than ``fault_after_s`` the trial is spoiled: it is aborted (never learned from),
    the robot returns to the start and the trial is run again, up to ``max_repeats`` times in a
    campaign (a host that was busy for a moment); one more, and the task faults and the robot is
    stopped (a dead or failing sensor).
    """

    component: int = 2
    sign: float = 1.0
    offset_n: float = 0.0
    stale_after_s: float = 0.0025
    fault_after_s: float = 0.05
    max_repeats: int = 3

    def __post_init__(self) -> None:
        if self.component not in range(6):
            raise ConfigError(f"force.component must be 0..5 (Fx Fy Fz Tx Ty Tz), got {self.component}")
        if not 0 < self.stale_after_s <= self.fault_after_s:
            raise ConfigError("force.stale_after_s must be positive and at most force.fault_after_s")
        if self.max_repeats < 0:
            raise ConfigError(f"force.max_repeats must be zero or more, got {self.max_repeats}")


class RthsTask:
    """The hybrid experiment over RSI: trials of ILC + NPC + P, force from a sensor driver.

    ``sensor`` is a :class:`~rthshil.forcesource.ForceSource` (an :class:`ftsensor.FTSensor`).
    ``cycle_s`` is the robot's cycle, which sets the command period of the scenario.
    """

    name = "rths"
    needs: tuple[str, ...] = ("RKorr.Z",)  # the interface moves along the Base frame's Z
    AXIS_NEEDS = tuple(f"AK.{a}" for a in JOINTS)

    def __init__(self, scenario: Scenario, sensor: ForceSource, trials: int = 20, settle_s: float = 1.0,
                 return_s: float = 2.0, force: ForceChannel = ForceChannel(), command_limit_m: float = 0.05,
                 cycle_s: float = DEFAULT_CYCLE_S, space: str = "cartesian", arm: str = "kr16"):
        if space not in ("cartesian", "axis"):
            raise ValueError(f"correction space must be cartesian or axis, got {space!r}")
        # With axis corrections (AK) the interface's Z command becomes joint offsets on the PC, by
        # the arm model's inverse kinematics from the robot's own axis angles at RSI_ON (ASPos).
        self.space, self.arm = space, arm
        if space == "axis":
            self.needs = self.AXIS_NEEDS
        self._ik = None
        self._last_axis: tuple[float, ...] = ZERO
        self.scenario = at_command_period(scenario, cycle_s)
        self.sensor = sensor
        self.force = force
        self.loop = HybridLoop(self.scenario, command_limit_m=command_limit_m)
        self.driver = TrialDriver(self.loop, trials, settle_cycles=round(settle_s / cycle_s),
                                  return_cycles=round(return_s / cycle_s), divergence_limit_m=command_limit_m)
        self.dt = self.scenario.solver.dt_s
        self.per_cycle = self.scenario.solver.command_every
        self.z0 = self.loop.z0
        self.fault: str | None = None
        self._last_f = self.scenario.static_interface_force_n
        self._forces: list[float] = []
        self._row: tuple[float, ...] = NO_ROW
        self._spoiled: str | None = None
        self.spoiled_trials = 0  # trials the host spoiled (a stale sensor): counted against max_repeats
        self.force_age = Histogram(100_000)  # age (us) of the force sample each step used (last bin: >= 100 ms)

    def _spoil(self, reason: str) -> None:
        """Abort the trial the host spoiled and run it again; past ``max_repeats``, a fault."""
        self._spoiled = None
        driver = self.driver
        if self.spoiled_trials >= self.force.max_repeats:
            self.fault = f"{reason} (trial {driver.trial}; {self.spoiled_trials} trials repeated already)"
            driver.abort_trial(reason)
            driver.stop()
        else:
            self.spoiled_trials += 1
            log.warning("trial %d spoiled: %s; aborted, not learned from, run again", driver.trial, reason)
            driver.abort_trial(reason, repeat=True)

    # -- an operator's actions (from the monitor, on the housekeeping side) ----------------------
    def operator_abort(self, reason: str = "aborted by the operator") -> str:
        """Abort the present trial: not learned from, the robot returns to the start, the trial
        is run again. Returns what happened, for the operator."""
        driver = self.driver
        if driver.phase != "trial":
            return f"no trial running (phase {driver.phase}): nothing to abort"
        n = driver.trial
        driver.abort_trial(reason, repeat=True)
        return f"trial {n} aborted, not learned from; it runs again after the return"

    def operator_stop(self) -> None:
        """The operator stopped the robot: a trial running is aborted (not learned from), and the
        campaign ends there."""
        self.driver.abort_trial("stopped by the operator")
        self.driver.stop()

    def operator_hold(self, held: bool) -> str:
        """Hold the campaign before its next trial (a trial running ends first), or release it."""
        self.driver.held = held
        if held:
            return ("held: the next trial waits at the start pose until released"
                    + (f" (trial {self.driver.trial} runs to its end first)" if self.phase == "trial" else ""))
        return "released: the next trial starts after its settle"

    @property
    def phase(self) -> str:
        return self.driver.phase

    @property
    def finished(self) -> bool:
        return self.driver.finished

    @property
    def results(self) -> list[TrialResult]:
        return self.driver.results

    def on_cycle(self, msg: RobMessage, t_robot: float, cycles: int, t_arrival: float) -> tuple[float, ...]:
        pose = msg.pose("RIst")
        driver = self.driver
        if pose is None:
            self.fault = "the robot sends no RIst: the rths task needs the actual pose"
            return self._hold()
        if self.space == "axis" and self._ik is None:
            joints = msg.pose("ASPos") or msg.pose("AIPos")
            if joints is None:
                self.fault = "axis corrections need the robot's axis angles: add DEF_ASPos to the SEND part"
                return ZERO
            from ..robot_arm import FlangeIK

            self._ik = FlangeIK(self.arm, [math.radians(v) for v in joints])
        forces = self._force_samples(cycles, t_arrival) if driver.wants_forces else ()
        ready = True
        if driver.phase == "settle":  # a trial starts only when the sensor delivers
            s = self.sensor.valid_sample_at(t_arrival)
            ready = s is not None and t_arrival - s.t <= self.force.stale_after_s
        if self._spoiled is not None:
            self._spoil(self._spoiled)
            self._row = (PHASE_CODES[driver.phase], driver.trial, -1, NAN, NAN, NAN, NAN, NAN)
            return self._hold()
        zad = driver.cycle(pose[2] * 1e-3, forces, cycles, ready)
        row = driver.row
        self._row = row if row is not None else (PHASE_CODES[driver.phase], driver.trial, -1, NAN, NAN, NAN, NAN, NAN)
        return self._correction(zad)

    def _hold(self) -> tuple[float, ...]:
        return self._correction(self.driver.command)

    def _correction(self, zad: float) -> tuple[float, ...]:
        """The command zad (m) as the reply's correction: RKorr Z (mm), or AK A1..A6 (deg)."""
        dz = zad - self.z0
        if self.space == "axis":
            try:
                dq = self._ik.offset(0.0, 0.0, dz)  # type: ignore[union-attr]
            except Exception as exc:  # out of reach: stop, never a wild joint command
                self.fault = f"axis corrections: {exc}"
                return self._last_axis
            self._last_axis = tuple(math.degrees(v) for v in dq)
            return self._last_axis
        return self._z_only(dz * 1e3)

    def _force_samples(self, cycles: int, t_arrival: float) -> list[float]:
        """F' of each 1 ms step since the last datagram, newest valid sample at each step's start.

        Why the PC clock: the sensor's samples carry the PC's monotonic time, and the robot's
        IPOC clock is not synchronised with it. The steps are therefore placed on the PC clock,
        backwards from this datagram's arrival (the PC instant nearest to the robot's
        measurement, later by the one-way latency, about 0.1 ms on a direct link): the last
        step starts ``dt`` before the arrival. The robot's clock (IPOC) counts the steps, the
        PC's clock picks their force samples.
        """
        n = cycles * self.per_cycle
        forces = self._forces
        forces.clear()
        fc, dt = self.force, self.dt
        invalid = 0
        for i in range(n):
            t_i = t_arrival - (n - i) * dt
            s = self.sensor.valid_sample_at(t_i)
            age = t_i - s.t if s is not None else math.inf
            self.force_age.add(round(age * 1e6) if age < 0.1 else 99_999)
            if age > fc.stale_after_s:
                invalid += 1
                if age > fc.fault_after_s and self._spoiled is None:
                    self._spoiled = f"force sensor: no valid force for {age * 1e3:.0f} ms"
            if s is not None:
                self._last_f = fc.sign * s.wrench[fc.component] + fc.offset_n
            forces.append(self._last_f)
        if invalid:
            self.driver.count_invalid_forces(invalid)
        return forces

    @staticmethod
    def _z_only(z_mm: float) -> tuple[float, ...]:
        return (0.0, 0.0, z_mm, 0.0, 0.0, 0.0)

    def record_row(self) -> tuple[float, ...]:
        return self._row

    def on_rejected_measurement(self, reason: str) -> None:
        """A trial with a rejected measurement is not learned from: it is repeated."""
        self.driver.taint(f"rejected measurement ({reason})")

    def on_link_lost(self) -> None:
        if self.phase == "trial":
            self.fault = f"link lost in trial {self.driver.trial}: trial aborted, not learned from"
            self.driver.abort_trial("link lost")
            self.driver.stop()

    def summary(self) -> dict:
        return {"task": self.name, "phase": self.phase, "command_period_s": self.scenario.solver.command_period_s,
                "fault": self.fault, "repeated_trials": self.driver.repeats, "held": self.driver.held,
                "force_age_us": self.force_age.percentiles((50, 99, 99.9, 99.99)),
                "trials": [r.as_dict() for r in self.results]}
