"""``site``: the robot as OpenSees' experimental site, one RSI cycle at a time.

The task is the RSI server's side of ``rthshil site``: each datagram it reads the robot's Z
(``RIst``, from where it stood at the first datagram) and the sensor's newest valid force,
hands both to the :class:`~rthshil.control.site.SiteCore` (the same pure core whichever lab is
behind it) and returns the core's command as ``RKorr.Z``. The client's session
(:mod:`rthshil.site`) puts the trials into the same core and reads its readings; it runs in the
same event loop, so no lock is needed.

No valid force while a reading depends on it, for longer than a hold waits (the probe, a slow
hold: ``site.slow.sensor_dead_s``) or than real-time steps can (the channel's ``fault_after_s``),
is a dead sensor: the run faults with the robot held. Before that (the robot resting, no client
yet) a gap longer than ``fault_after_s`` is counted; the oldest force a reading waited on is in
the summary (``max_force_age_ms``). A stale sample is never part of a mean (the rest at the
start, a hold's reading): that mean takes one more cycle. The server's own rules (limits,
implausible poses, the watchdog) apply as for every task.
The record row of a cycle: phase (0 settle or probe, 1 the client's trials, 3 held or done),
the client's trial count, the cycle, the target, the command and the measured Z (m, absolute
from the start's zero), the axis force less the start's (N).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..control.site import SiteCore
from ..control.trials import TrialResult
from ..protocol.codec import RobMessage
from .forces import SensorTurn
from .forcesource import ForceSource, sensor_status
from .settings import ForceChannel
from .tasks import NAN, NO_ROW, Progress

PHASE_ROW = {"settle": 0, "probe": 0, "ready": 1, "held": 3, "done": 3}
PHASE_PROGRESS = {"settle": "settle", "probe": "settle", "ready": "trial", "held": "done", "done": "done"}


class SiteTask:
    """The site's RSI task: RKorr Z from the core, F' from a sensor."""

    name = "site"
    space = "cartesian"
    needs: tuple[str, ...] = ("RKorr.Z",)

    def __init__(self, core: SiteCore, sensor: ForceSource, force: ForceChannel):
        self.core = core
        self.sensor = sensor
        self.force = force
        self.fault: str | None = None
        self.cycles = 0
        self.stale_cycles = 0
        self.sensor_gaps = 0  # cycles without a valid force for fault_after_s while nothing was read
        self.max_force_age_s = 0.0  # the oldest newest-valid force while a reading depended on it
        self.rejected_measurements = 0
        self._home_mm: float | None = None
        self._row: tuple[float, ...] = NO_ROW
        self.turn = SensorTurn(force)  # with a tool on the channel: the sensor's orientation

    @property
    def finished(self) -> bool:
        return self.core.phase == "done"

    def force_now(self, t: float) -> float:
        """F' (N) of the newest valid sample at ``t`` (monotonic s), NaN if it is stale."""
        s = self.sensor.valid_sample_at(t)
        if s is None or t - s.t > self.force.stale_after_s:
            return math.nan
        return self.force.force(s.wrench, self.turn.now)

    def axis_force_now(self, t: float) -> np.ndarray:
        """The axis force (N) less the start's, NaN if stale: what a real-time reading sends."""
        return np.array([self.force_now(t)]) - self.core.f_home

    def on_cycle(self, msg: RobMessage, t_robot: float, cycles: int, t_arrival: float,
                 late: int = 0) -> tuple[float, ...]:
        self.cycles += 1
        core = self.core
        pose = msg.pose("RIst")
        if pose is None:
            self._fail("the robot sends no RIst: the site needs the actual pose")
            return self._correction(core.ramp.command)
        self.turn.update(pose)
        if self._home_mm is None:
            self._home_mm = pose[2]
        measured = np.array([(pose[2] - self._home_mm) * 1e-3])
        f = self.force_now(t_arrival)
        if not math.isfinite(f):
            self.stale_cycles += 1
            s = self.sensor.valid_sample_at(t_arrival)
            age = t_arrival - s.t if s is not None else math.inf
            if core.measuring:
                self.max_force_age_s = max(self.max_force_age_s, min(age, 1e3))
                held = core.dead_sensor_after_s
                if age > (held if held is not None else self.force.fault_after_s):
                    self._fail(f"force sensor: no valid force for {min(age, 1e3) * 1e3:.0f} ms")
            elif age > self.force.fault_after_s:
                self.sensor_gaps += 1  # nothing was being read: counted
        cmd = core.cycle(t_arrival, measured, np.array([f]))
        z0 = self._home_mm * 1e-3
        self._row = (PHASE_ROW[core.phase], core.trials, self.cycles, z0 + float(core.x_target[0]),
                     z0 + float(cmd[0]), z0 + float(measured[0]), float(core.force[0]), NAN)
        return self._correction(cmd)

    def _fail(self, why: str) -> None:
        if self.fault is None:
            self.fault = why
        self.core.hold(why)

    @staticmethod
    def _correction(cmd: np.ndarray) -> tuple[float, ...]:
        return (0.0, 0.0, float(cmd[0]) * 1e3, 0.0, 0.0, 0.0)

    def on_link_lost(self) -> None:
        if self.core.phase not in ("done",):
            self._fail("link lost: the robot went silent")

    def on_rejected_measurement(self, reason: str) -> None:
        self.rejected_measurements += 1

    def record_row(self) -> tuple[float, ...]:
        return self._row

    def after_reply(self) -> None:
        pass

    ahead_s: float | None = None  # nothing to do before a datagram: the simulation's step comes by TCP

    def ahead(self, t_arrival: float) -> None:
        pass

    @property
    def results(self) -> Sequence[TrialResult]:
        return ()

    @property
    def results_made(self) -> Sequence[TrialResult]:
        return ()

    def progress(self) -> Progress | None:
        return Progress(PHASE_PROGRESS[self.core.phase], self.core.trials, 0, 0, self.core.phase == "held",
                        self.stale_cycles)

    def sensor_status(self) -> dict[str, float]:
        return sensor_status(self.sensor)

    def operator_stop(self) -> None:
        self._fail("stopped by the operator")

    def operator_abort(self) -> tuple[bool, str]:
        return False, "a site has no trials of its own to abort: stop it, or end the client's analysis"

    def operator_hold(self, held: bool) -> tuple[bool, str]:
        return False, "a site follows its client: holding it would break the client's analysis (stop it instead)"

    def summary(self) -> dict:
        return {"task": self.name, "cycles": self.cycles, "fault": self.fault, "stale_force_cycles": self.stale_cycles,
                "sensor_gap_cycles": self.sensor_gaps, "max_force_age_ms": self.max_force_age_s * 1e3,
                "rejected_measurements": self.rejected_measurements, "site": self.core.summary()}


__all__ = ["SiteTask"]
