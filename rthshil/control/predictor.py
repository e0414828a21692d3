"""Real-time hybrid simulation's actuator side: a predictor-corrector between the client's steps (pure).

The client (OpenSees) integrates at its own step ``dt`` and sends each step's target (the
interface axes' displacement, velocity and acceleration, m from the start) tagged with its
analysis time. The robot moves every cycle (4 ms), so between the targets the site makes a
continuous motion, as OpenFresco's three-loop architecture does:

* the site's clock ``s`` (analysis time) runs with the wall clock from the first target on;
* while targets up to ``s`` have arrived, the motion interpolates between the two around ``s``
  (cubic Hermite on their displacements and velocities): the *corrector*;
* while the next target is late, the motion extrapolates the newest one (its displacement,
  velocity and acceleration): the *predictor*, for at most ``max_extrapolation_s`` (default: one
  client step, the time the client has to send the next target after its reply). Beyond that
  the clock waits for the client: the test runs slower there instead of the robot running ahead
  of the analysis; every wait is counted (``clock_waits``, ``clock_waited_ms``).

The command leads this motion by the transfer system's delay: ``compensator = "lead"`` evaluates
it ahead by as much analysis time as the clock advanced over the last ``lead_s`` of wall time
(``lead_s`` itself while the client keeps real time, less while the clock waits for it: the robot
must be where the analysis will be when the command reaches it; the client's own trajectory is
the best predictor there is); ``"extrapolation"``
and ``"ats"`` hand the motion to the project's compensators (:mod:`rthshil.control.compensators`).
A target that arrives after its instant on the site's clock (plus ``late_after_s``) is counted
late.
The reply to a step is due when the clock reaches it (:meth:`PredictorCorrector.due_wall`): that
paces the client at real time.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..base.stats import Histogram
from ..model.settings import CompensatorSettings
from ..model.sitesettings import RealtimeSettings
from .compensators import Compensator, make_compensator

CATCH_UP_RATE = 1.25  # the command's analysis time runs at most this much faster than the wall clock


class PredictorCorrector:
    def __init__(self, settings: RealtimeSettings, cycle_s: float, axes: int, lead_s: float):
        self.s = settings
        self.axes = axes
        self.lead_s = lead_s if settings.compensator == "lead" else 0.0
        self.compensators: list[Compensator] | None = None
        if settings.compensator in ("extrapolation", "ats"):
            cs = CompensatorSettings(kind=settings.compensator, delay_s=lead_s)
            self.compensators = [make_compensator(cs, cycle_s) for _ in range(axes)]
        self._targets: deque[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=64)
        self.command = np.zeros(axes)
        self.late_steps = 0
        self.steps = 0
        self.clock_waits = 0  # times the clock waited for the client
        self.clock_waited_s = 0.0
        self.max_lateness_s = 0.0
        self.interval_us = Histogram(1_000_000)  # wall time between a step's target and the next one's
        self._clock: float | None = None  # the site's analysis time (s) at wall time _wall
        self._step_s = 0.0  # the client's step, from its last two targets
        self._wall = 0.0
        self._waiting = False
        self._last_arrival: float | None = None
        self._history: deque[tuple[float, float]] = deque()  # (wall, clock) of the last lead_s of cycles
        self.lead_used_s = 0.0  # the last cycle's lead in analysis time
        self._command_time: float | None = None  # the analysis time the last command was for
        self._command_wall = 0.0
        self._sent: deque[tuple[float, float]] = deque(maxlen=256)  # (wall, command time) of the last commands

    @property
    def max_extrapolation_s(self) -> float:
        """How far the clock may run past the newest target: the setting, or one client step."""
        m = self.s.max_extrapolation_s
        return self._step_s if m is None else m

    @property
    def newest_time(self) -> float:
        """The analysis time of the newest target (s)."""
        return self._targets[-1][0] if self._targets else 0.0

    def clock(self, now_wall: float) -> float | None:
        """The site's analysis time at ``now_wall`` (advanced to there), None before the first target."""
        if self._clock is None:
            return None
        limit = self.newest_time + self.max_extrapolation_s
        s = self._clock + (now_wall - self._wall)
        if s > limit:
            waited = s - max(limit, self._clock)
            if not self._waiting:
                self._waiting = True
                self.clock_waits += 1
            self.clock_waited_s += waited
            s = limit
        self._clock, self._wall = max(s, self._clock), now_wall
        return self._clock

    def due_wall(self, t_client: float, now_wall: float) -> float:
        """The wall time (s) at which the robot is where step ``t_client`` puts it: the command for
        that analysis time sent, plus the delay it leads by (now, if that has passed). Without a
        lead: when the clock reaches it."""
        s = self.clock(now_wall)
        if s is None:
            return now_wall
        if self.compensators is not None or self.lead_s == 0.0 or self._command_time is None:
            return now_wall if t_client <= s else now_wall + (t_client - s)
        sent = self._sent
        if self._command_time >= t_client:  # sent already: when, from the commands' history
            w = sent[-1][0]
            later: tuple[float, float] | None = None
            for w0, c0 in reversed(sent):  # newest first: the crossing is a cycle or two back
                if later is not None:
                    w1, c1 = later
                    if c0 < t_client <= c1:
                        w = w0 + (w1 - w0) * (t_client - c0) / (c1 - c0)
                        break
                    w = w0
                later = (w0, c0)
            return max(now_wall, w + self.lead_s)
        return now_wall + (t_client - self._command_time) + self.lead_s

    def target(self, t_client: float, disp: np.ndarray, vel: np.ndarray, accel: np.ndarray, now_wall: float) -> bool:
        """A step's target arrived at ``now_wall``; True if it is late. A step that does not move the
        analysis time on (a second trial of the same step) replaces the newest."""
        item = (t_client, np.asarray(disp, float).copy(), np.asarray(vel, float).copy(),
                np.asarray(accel, float).copy())
        if self._clock is None:
            self._clock, self._wall = t_client, now_wall
        if self._targets and t_client <= self._targets[-1][0]:
            self._targets[-1] = item
            return False
        s_free = self._clock + (now_wall - self._wall)  # where the clock would be, had it not waited
        prev = self._targets[-1][0] if self._targets else t_client
        self._step_s = max(t_client - prev, 0.0) or self._step_s
        self._targets.append(item)
        self.clock(now_wall)
        self._waiting = False
        self.steps += 1
        if self._last_arrival is not None:
            self.interval_us.add(round((now_wall - self._last_arrival) * 1e6))
        self._last_arrival = now_wall
        lateness = s_free - t_client
        self.max_lateness_s = max(self.max_lateness_s, lateness)
        if lateness > self.s.late_after_s:  # it arrived after its instant on the site's clock
            self.late_steps += 1
            return True
        return False

    def motion(self, s: float) -> np.ndarray:
        """The continuous motion at analysis time ``s`` (m per axis)."""
        ts = self._targets
        if not ts:
            return self.command
        t1, x1, v1, a1 = ts[-1]
        if s >= t1:  # the predictor: the newest target extrapolated
            h = s - t1
            return x1 + v1 * h + 0.5 * a1 * h * h
        # the corrector: cubic Hermite between the two targets around s
        for i in range(len(ts) - 1, 0, -1):
            ta, xa, va, _ = ts[i - 1]
            tb, xb, vb, _ = ts[i]
            if ta <= s <= tb:
                d = tb - ta
                u = (s - ta) / d
                h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
                h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
                return h00 * xa + h10 * d * va + h01 * xb + h11 * d * vb
        return ts[0][1]  # before the oldest kept: its displacement

    def cycle(self, now_wall: float, measured_m: np.ndarray) -> np.ndarray:
        """One robot cycle: the command (m per axis, from the start)."""
        s = self.clock(now_wall)
        if s is None:
            return self.command
        if self.compensators is None:
            # the command's analysis time: s + lead, but never backwards and at most a quarter
            # faster than the wall clock (a lead that grows as the clock resumes would make the
            # robot jump; a quarter lets it catch up)
            c = s + self._lead(now_wall, s)
            if self._command_time is not None:
                c = min(max(c, self._command_time),
                        self._command_time + CATCH_UP_RATE * (now_wall - self._command_wall))
            self._command_time, self._command_wall = c, now_wall
            self._sent.append((now_wall, c))
            cmd = self.motion(c)
        else:
            x_t = self.motion(s)
            cmd = np.array([c.command(float(x), float(m), float(u))
                            for c, x, m, u in zip(self.compensators, x_t, measured_m, self.command)])
        self.command = cmd
        return cmd

    def _lead(self, now_wall: float, s: float) -> float:
        """The analysis time the clock advanced over the last ``lead_s`` of wall time."""
        h = self._history
        h.append((now_wall, s))
        back = now_wall - self.lead_s
        while len(h) > 2 and h[1][0] <= back:
            h.popleft()
        (w0, s0), (w1, s1) = h[0], h[1] if len(h) > 1 else h[0]
        if back < w0:  # not that much history yet: as if at real time before it
            s_back = s0 - (w0 - back)
        else:  # between the two oldest cycles kept
            s_back = s0 + (s1 - s0) * ((back - w0) / (w1 - w0) if w1 > w0 else 0.0)
        self.lead_used_s = s - s_back
        return self.lead_used_s

    def hold(self) -> None:
        """Stop: the command stays where it is (a lost client)."""
        self._targets.clear()
        self._clock = None
        self._history.clear()
        self._command_time = None
        self._sent.clear()

    def summary(self) -> dict:
        return {"steps": self.steps, "late_steps": self.late_steps, "clock_waits": self.clock_waits,
                "clock_waited_ms": self.clock_waited_s * 1e3, "max_lateness_ms": self.max_lateness_s * 1e3,
                "lead_ms": self.lead_s * 1e3, "step_interval_us": self.interval_us.percentiles((50, 99, 99.9)),
                "compensator": self.s.compensator,
                "compensators": None if self.compensators is None else [c.summary() for c in self.compensators]}


__all__ = ["PredictorCorrector"]
