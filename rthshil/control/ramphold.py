"""Slow hybrid simulation's actuator side: ramp to each trial displacement, hold, read (pure).

:class:`RampHold` is fed one robot cycle at a time (the measured positions and forces of the
interface axes, m and N, relative to the start) and returns the command. A new target starts a
cosine ramp from the present command, as long as the robot's speed limit and per-cycle step
allow (``max_speed_mm_s``, and at most 90 % of the step limit the server bounds with); then the
command holds. The hold is judged after ``settle_s``: once the measured position is within
``tolerance_mm`` of the target, force and position are averaged over ``average_s`` and the
reading is :attr:`RampHold.reading`. A hold that does not settle within ``settle_timeout_s``
(a compliant robot, a stiff specimen) is corrected by its error, up to ``corrections`` times;
after that the reading is taken anyway and counted as unsettled. A stale force (NaN) inside the
averaging window is left out (the window takes one more cycle): a reading never holds a sample
the sensor did not give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.sitesettings import SlowSettings


@dataclass(frozen=True)
class Reading:
    """What a settled hold measured (per axis): mean force (N), mean position (m), and how."""

    force_n: np.ndarray
    position_m: np.ndarray
    settled: bool
    corrections: int
    cycles: int  # from the target to the reading


class RampHold:
    def __init__(self, settings: SlowSettings, cycle_s: float, axes: int, max_step_m: float):
        self.s = settings
        self.cycle_s = cycle_s
        self.step_m = min(settings.max_speed_mm_s * 1e-3 * cycle_s, 0.9 * max_step_m)
        self.settle_cycles = max(1, math.ceil(settings.settle_s / cycle_s - 1e-9))
        self.average_cycles = max(1, math.ceil(settings.average_s / cycle_s - 1e-9))
        self.timeout_cycles = max(self.settle_cycles, math.ceil(settings.settle_timeout_s / cycle_s))
        self.tol = settings.tolerance_mm * 1e-3
        self.command = np.zeros(axes)
        self.target = np.zeros(axes)
        self.reading: Reading | None = None
        self.phase = "idle"  # idle (nothing asked), ramp, settle, average, read
        self.unsettled = 0  # readings taken without the position settled
        self.corrections_total = 0
        self.stale_skipped = 0  # cycles left out of an average because their force sample was stale
        self.max_step_sent_m = 0.0
        self._start = self.command.copy()
        self._end = self.command.copy()
        self._n = self._k = 0
        self._corr = 0
        self._cycles = 0
        self._sum_f = np.zeros(axes)
        self._sum_x = np.zeros(axes)

    def impose(self, target_m: np.ndarray) -> bool:
        """A new target (m per axis, from the start). False if it is the one already read (its
        reading stands)."""
        target_m = np.asarray(target_m, dtype=float)
        if self.reading is not None and np.max(np.abs(target_m - self.target)) <= self.s.same_target_mm * 1e-3:
            return False
        self.target = target_m.copy()
        self.reading = None
        self._corr = 0
        self._cycles = 0
        self._ramp_to(target_m)
        return True

    def _ramp_to(self, end: np.ndarray) -> None:
        self._start, self._end = self.command.copy(), end.copy()
        span = float(np.max(np.abs(end - self._start)))
        # a cosine ramp's largest step over n cycles is span * sin(pi / 2n) <= span * pi / 2n
        self._n = max(1, math.ceil(math.pi * span / (2.0 * self.step_m) - 1e-9))
        self._k = 0
        self.phase = "ramp"

    def hold(self) -> None:
        """Stop where the command is (a lost client): no ramp, no reading pending."""
        self._end = self.command.copy()
        self.phase = "idle"

    def cycle(self, measured_m: np.ndarray, force_n: np.ndarray) -> np.ndarray:
        """One robot cycle: the command (m per axis, from the start) to send."""
        self._cycles += 1
        if self.phase == "ramp":
            self._k += 1
            w = 0.5 * (1.0 - math.cos(math.pi * self._k / self._n))
            new = self._start + (self._end - self._start) * w
            self.max_step_sent_m = max(self.max_step_sent_m, float(np.max(np.abs(new - self.command))))
            self.command = new
            if self._k >= self._n:
                self.phase, self._k = "settle", 0
        elif self.phase == "settle":
            self._k += 1
            if self._k >= self.settle_cycles:
                off = float(np.max(np.abs(measured_m - self.target)))
                if off <= self.tol:  # (NaN is never within it)
                    self._begin_average()
                elif self._k >= self.timeout_cycles and np.isfinite(off):
                    if self._corr < self.s.corrections:
                        self._corr += 1
                        self.corrections_total += 1
                        self._ramp_to(self.command + (self.target - measured_m))
                    else:
                        self.unsettled += 1
                        self._begin_average()
        elif self.phase == "average":
            if not (np.all(np.isfinite(force_n)) and np.all(np.isfinite(measured_m))):
                self.stale_skipped += 1  # a stale force (or a lost cycle): not in the average, one more cycle
                return self.command
            self._k += 1
            self._sum_f += force_n
            self._sum_x += measured_m
            if self._k >= self.average_cycles:
                n = self._k
                settled = float(np.max(np.abs(self._sum_x / n - self.target))) <= self.tol
                self.reading = Reading(self._sum_f / n, self._sum_x / n, settled, self._corr, self._cycles)
                self.phase = "read"
        return self.command

    def _begin_average(self) -> None:
        self.phase, self._k = "average", 0
        self._sum_f[:] = 0.0
        self._sum_x[:] = 0.0


__all__ = ["RampHold", "Reading"]
