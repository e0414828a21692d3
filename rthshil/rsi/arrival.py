"""When the robot's next datagram will come, on the PC's clock (pure: the caller passes the times).

The KR C4 sends on its own clock's ticks; the PC sees each datagram later by the link and by
whatever held the sender (on the emulated lab, the event loop the emulator shares). The offset
of an arrival from its robot time (IPOC) is therefore the smallest one plus a delay that varies
from datagram to datagram and now and then is long. :class:`ArrivalForecast` follows the
median of that offset (a step of :data:`STEP_S` toward each new one: the median of a stationary
offset, a slow drift between the two clocks followed at that rate) and forecasts the next
arrival as its robot time plus the median. The last arrival plus a cycle would carry each
datagram's own delay into the next forecast, and twice the spread. An arrival more than
``reseed_s`` off the median (a cycle, on the server) starts the median afresh: the robot's
clock restarted or jumped without a new session, or the link's delay changed for good, which
steps of 5 us would take minutes to follow (a jump of 100 ms: 20 000 datagrams).
"""

from __future__ import annotations

import math

STEP_S = 5e-6  # the median's step per datagram (s): 40 datagrams to follow a 0.2 ms change


class ArrivalForecast:
    def __init__(self, step_s: float = STEP_S, reseed_s: float | None = None):
        if not (math.isfinite(step_s) and step_s > 0):
            raise ValueError(f"the forecast's step must be a positive time, got {step_s!r} s")
        if reseed_s is not None and not (math.isfinite(reseed_s) and reseed_s > 0):
            raise ValueError(f"the forecast's reseed time must be a positive time, got {reseed_s!r} s")
        self.step = step_s
        self.reseed = reseed_s
        self.offset: float | None = None  # the median of arrival - robot time (s)
        self.reseeds = 0  # times an arrival so far off the median started it afresh

    def reset(self) -> None:
        """A new session: the robot's clock starts again."""
        self.offset = None

    def seen(self, t_arrival: float, t_robot: float) -> None:
        """A datagram of robot time ``t_robot`` (s, from its IPOC) came at ``t_arrival`` (s, the PC's)."""
        d = t_arrival - t_robot
        m = self.offset
        if m is None or not math.isfinite(m):
            self.offset = d
        elif self.reseed is not None and abs(d - m) > self.reseed:
            self.offset = d
            self.reseeds += 1
        elif d > m:
            self.offset = m + self.step
        elif d < m:
            self.offset = m - self.step

    def next_at(self, t_robot_next: float) -> float | None:
        """When the datagram of robot time ``t_robot_next`` should come (s, the PC's); None before any."""
        return None if self.offset is None else t_robot_next + self.offset
