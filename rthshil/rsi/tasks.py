"""What the server does in each RSI cycle: the :class:`Task` interface, ``hold`` and ``sine``.

A task is called once per accepted ``<Rob>`` datagram with the message, the robot's time (s,
from IPOC differences), the number of cycles since the previous datagram (1, or more after a
missed one) and the monotonic arrival time (s). It returns the correction: Cartesian
``(X, Y, Z, A, B, C)`` in mm and degrees (``RKorr``), or with ``space = "axis"`` six axis
offsets A1..A6 in degrees (``AK``), measured from the pose where RSI was switched on
(``RSI_ON(#ABSOLUTE)``). The server bounds what it returns before it leaves the PC.

* ``hold``: zero correction, a link check.
* ``sine``: the latency benchmark's 3-D task-space sine, amplitude and frequency per axis,
  faded in and out over ``ramp_s`` (or a joint-space sine through ``AK``).
* ``rths``: the hybrid experiment (:mod:`rthshil.rsi.rths`).

Each task also gives the record row of its last cycle (:meth:`Task.record_row`), which the server
puts into its ring for the recorder and other listeners, and answers the operator's actions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, Sequence

from ..control.trials import TrialResult
from ..protocol.codec import RobMessage
from .settings import JOINTS, SineSettings

ZERO = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
NAN = math.nan
# (phase, trial, k, z, zad, z_meas, f_meas, f_damping) of a cycle outside any trial
NO_ROW = (NAN, 0, -1, NAN, NAN, NAN, NAN, NAN)


@dataclass(frozen=True)
class Progress:
    """Where a campaign of trials stands (what the monitor shows)."""

    phase: str  # settle, trial, return, done
    trial: int
    trials: int
    cycles_per_trial: int
    held: bool  # the operator holds it before its next trial
    invalid_force_samples: int  # in the present (or last) trial


class Task(Protocol):
    """What the server (and the monitor, and the runner) read of a task."""

    name: str
    space: str  # "cartesian": RKorr corrections; "axis": AK corrections
    needs: tuple[str, ...]  # RECEIVE tags the task cannot work without
    finished: bool
    fault: str | None

    def on_cycle(self, msg: RobMessage, t_robot: float, cycles: int, t_arrival: float,
                 late: int = 0) -> tuple[float, ...]:
        """The correction for this datagram (mm and deg, or deg per axis); ``late``: the robot's late
        packets since its last datagram (its ``Delay``), the cycles it held its last correction."""
        ...

    def on_link_lost(self) -> None:
        """The robot went silent (watchdog) or its clock moved: a running trial is lost."""
        ...

    def on_rejected_measurement(self, reason: str) -> None:
        """The server rejected a datagram of the robot's as implausible (its pose or correction)."""
        ...

    def record_row(self) -> tuple[float, ...]:
        """``(phase, trial, k, z_m, zad_m, z_meas_m, f_meas_n, f_damping_n)`` of the last cycle."""
        ...

    def after_reply(self) -> None:
        """The reply to the last datagram is sent: a part of the work the task put off until
        then (a trial's end: learning from it, one axis per reply)."""
        ...

    @property
    def ahead_s(self) -> float | None:
        """How long (s) before the next datagram is due the server calls :meth:`ahead`; None:
        never (a task with nothing to do before its datagram)."""
        ...

    def ahead(self, t_arrival: float) -> None:
        """Work for the datagram expected at ``t_arrival`` (monotonic s) done before it comes;
        :meth:`on_cycle` takes it if what it was worked out from still holds, else does its own."""
        ...

    @property
    def results(self) -> Sequence[TrialResult]:
        """The trials done so far (none for a task without trials), a trial still closing closed."""
        ...

    @property
    def results_made(self) -> Sequence[TrialResult]:
        """The results made so far, without closing a trial still closing (what an observer
        reads every few milliseconds on the event loop)."""
        ...

    def progress(self) -> Progress | None:
        """The campaign's state, or None for a task without trials."""
        ...

    def sensor_status(self) -> dict[str, float]:
        """The force sensor's counters and its newest sample's status word and flags ({} without one)."""
        ...

    def operator_stop(self) -> None:
        """The operator stopped the robot: a trial running is closed, not learned from."""
        ...

    def operator_abort(self) -> tuple[bool, str]:
        """Abort the trial running (not learned from, run again): (accepted, what happened)."""
        ...

    def operator_hold(self, held: bool) -> tuple[bool, str]:
        """Hold the campaign before its next trial, or release it: (accepted, what happened)."""
        ...

    def summary(self) -> dict: ...


class TrialFreeTask:
    """What a task without trials answers (``hold``, ``sine``): no record row, no results, no
    sensor, nothing for the operator to abort or hold."""

    name = "task"
    space = "cartesian"
    needs: tuple[str, ...] = ()
    finished = False
    fault: str | None = None

    def on_link_lost(self) -> None:
        pass

    def on_rejected_measurement(self, reason: str) -> None:
        pass

    def record_row(self) -> tuple[float, ...]:
        return NO_ROW

    def after_reply(self) -> None:
        pass

    ahead_s: float | None = None

    def ahead(self, t_arrival: float) -> None:
        pass

    @property
    def results(self) -> Sequence[TrialResult]:
        return ()

    @property
    def results_made(self) -> Sequence[TrialResult]:
        return ()

    def progress(self) -> Progress | None:
        return None

    def sensor_status(self) -> dict[str, float]:
        return {}

    def operator_stop(self) -> None:
        pass

    def operator_abort(self) -> tuple[bool, str]:
        return False, f"the {self.name} task has no trials to abort"

    def operator_hold(self, held: bool) -> tuple[bool, str]:
        return False, f"the {self.name} task has no trials to {'hold' if held else 'release'}"


class HoldTask(TrialFreeTask):
    """Zero correction: the first connection with a real KR C4, a link check."""

    name = "hold"

    def __init__(self, duration_s: float | None = None):
        self.duration = duration_s
        self.finished = False
        self.fault: str | None = None
        self.cycles = 0

    def on_cycle(self, msg, t_robot, cycles, t_arrival, late=0):
        self.cycles += 1
        if self.duration is not None and t_robot >= self.duration:
            self.finished = True
        return ZERO

    def summary(self) -> dict:
        return {"task": self.name, "cycles": self.cycles}


class SineTask(TrialFreeTask):
    """The latency benchmark's sine, in task space (RKorr X, Y, Z) or joint space (AK)."""

    name = "sine"

    def __init__(self, settings: SineSettings = SineSettings()):
        self.settings = settings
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
        s = self.settings
        if t >= s.duration_s:
            return (0.0, 0.0, 0.0)
        fade = self._fade(t)
        return tuple(a * fade * math.sin(2.0 * math.pi * f * t)  # type: ignore[return-value]
                     for a, f in zip(s.amplitude_mm, s.frequency_hz))

    def _fade(self, t: float) -> float:
        s = self.settings
        fade = min(1.0, t / s.ramp_s, (s.duration_s - t) / s.ramp_s) if s.ramp_s > 0 else 1.0
        return 0.5 - 0.5 * math.cos(math.pi * max(0.0, fade))

    def command_axes(self, t: float) -> tuple[float, ...]:
        """The joint-space sine (deg, A1..A6) at robot time ``t``."""
        s = self.settings
        if t >= s.duration_s:
            return (0.0,) * 6
        v = s.amplitude_deg * self._fade(t) * math.sin(2.0 * math.pi * s.axis_frequency_hz * t)
        return tuple(v if on else 0.0 for on in self._joint)

    def on_cycle(self, msg, t_robot, cycles, t_arrival, late=0):
        if self.space == "axis":
            corr = self.command_axes(t_robot)
            self.commanded.append((t_robot, *corr))
            joints = msg.pose("AIPos")
            if joints is not None:
                self.measured_axes.append((t_robot, *joints))
            if t_robot >= self.settings.duration_s:
                self.finished = True
            return corr
        x, y, z = self.command(t_robot)
        self.commanded.append((t_robot, x, y, z))
        pose = msg.pose("RIst")
        if pose is not None:
            self.measured.append((t_robot, pose[0], pose[1], pose[2]))
        if t_robot >= self.settings.duration_s:
            self.finished = True
        return (x, y, z, 0.0, 0.0, 0.0)

    def on_link_lost(self) -> None:
        if not self.finished:
            self.fault = "link lost during the sine"

    def on_rejected_measurement(self, reason: str) -> None:
        self.rejected_measurements += 1  # not in the record: the delay fit never sees it

    def summary(self) -> dict:
        return {"task": self.name, "cycles": len(self.commanded), "fault": self.fault,
                "rejected_measurements": self.rejected_measurements, **self.settings.__dict__}
