"""The robot's clock, from the IPOC time stamps of its datagrams (pure: no socket, no clock of ours).

The KR C4 stamps each ``<Rob>`` datagram with its IPOC, which counts milliseconds: it advances by
the configured cycle (:attr:`~rthshil.model.period.CommandPeriod.ipoc_step`, 4 at ``#IPO_FAST``)
per datagram. :meth:`RobotClock.classify` tells the server what a datagram's IPOC means:

* ``first``: the session's first datagram (RSI_ON);
* ``ok``: one cycle on; ``gap``: k cycles on (k - 1 missed: the task integrates through them);
* ``stale``: an old or repeated IPOC (answered with the last correction, the task not advanced);
* ``jump``: not a whole number of cycles, or more than ``max_catch_up_cycles``: rejected; only when
  the stream carries on from the new value for :data:`RESYNC_AFTER` datagrams is it the robot's
  clock that moved (a new RSI session without a pause): ``resync``.

A stream that advances by exactly 1 every datagram counts cycles, not ms (the ROS and other
simulators): agreed over the session's first :data:`ESTABLISH_AFTER` datagrams, never by one.
The step the stream shows most over its first :data:`STEP_CHECK_AFTER` datagrams is checked
against the configured one (:meth:`RobotClock.vote`): a robot running another cycle than the
configuration says is a fault, not a silently slower model.
"""

from __future__ import annotations

import logging

from ..model.period import CommandPeriod

log = logging.getLogger("rthshil.server")

# datagrams after which the stream's IPOC step is compared with the configured one
STEP_CHECK_AFTER = 25
# consecutive datagrams on a new IPOC clock before the server believes it (a new session)
RESYNC_AFTER = 5
# datagrams over which a session agrees whether its IPOC counts milliseconds or cycles
ESTABLISH_AFTER = 4


class RobotClock:
    def __init__(self, period: CommandPeriod, max_catch_up_cycles: int):
        self.period = period
        self.ipoc_step = period.ipoc_step  # the configured IPOC advance per cycle
        self.max_catch_up = max_catch_up_cycles
        self.stream_step: int | None = None  # the advance the stream showed most in its first datagrams
        self._seen = 0  # datagrams that parsed, over the server's life
        self._seen_last: int | None = None
        self._step_votes: dict[int, int] = {}
        self.reset_session()

    def reset_session(self) -> None:
        self.ipoc0: int | None = None
        self.last_ipoc: int | None = None
        self.robot_time = 0.0  # s since the session's first datagram
        self._unit: int | None = None  # IPOC units per cycle, once agreed with the stream
        self._est: list[int] = []
        self._jump_last: int | None = None
        self._jump_run = 0

    @property
    def counts_cycles(self) -> bool:
        """The stream's IPOC counts cycles (1 per datagram), not ms."""
        return self._unit == 1 and self.ipoc_step != 1

    def vote(self, ipoc: int) -> str | None:
        """Count this datagram's step towards the stream's; a fault text once, when it disagrees."""
        if self._seen_last is not None and self._seen < STEP_CHECK_AFTER:
            d = ipoc - self._seen_last
            if 0 < d < 1_000_000:
                self._step_votes[d] = self._step_votes.get(d, 0) + 1
        self._seen_last = ipoc
        self._seen += 1
        if self._seen != STEP_CHECK_AFTER or not self._step_votes:
            return None
        self.stream_step = max(self._step_votes, key=self._step_votes.__getitem__)
        if self.stream_step == 1 and self._unit == 1:
            log.info("the robot's IPOC counts cycles, not ms: %g ms per step from [server] cycle_ms",
                     self.period.cycle_ms)
            return None
        if self.stream_step != self.ipoc_step:
            return (f"the robot's IPOC advances by {self.stream_step} per datagram, but the configured cycle is "
                    f"{self.period.cycle_ms:g} ms (IPOC step {self.ipoc_step}): set [server] cycle_ms to the "
                    "RSI_ON cycle (4 for #IPO_FAST, 12 for #IPO)")
        return None

    def classify(self, ipoc: int) -> tuple[str, int]:
        """What this IPOC means (module docstring) and the cycles it advances."""
        if self.last_ipoc is None:
            return "first", 1
        d = ipoc - self.last_ipoc
        if d <= 0:
            return "stale", 1
        unit = self._unit if self._unit is not None else self._establish(d)
        cycles, rem = divmod(d, unit)
        if rem or cycles > self.max_catch_up:
            return ("resync", 1) if self._jump(ipoc) else ("jump", 0)
        return ("gap" if cycles > 1 else "ok"), cycles

    def accept(self, ipoc: int) -> None:
        """The datagram was taken: the clock moves to it."""
        if self.ipoc0 is None:
            self.ipoc0 = ipoc
        self._jump_run = 0
        self.last_ipoc = ipoc
        self.robot_time = (ipoc - self.ipoc0) / (self._unit or self.ipoc_step) * self.period.cycle_s

    def _establish(self, d: int) -> int:
        """The IPOC units per cycle for now, agreed over the session's first datagrams."""
        if d == 1 and self.ipoc_step != 1:
            self._est.append(1)
            unit = 1
        else:
            self._est.append(d)
            unit = self.ipoc_step
        if len(self._est) >= ESTABLISH_AFTER:
            self._unit = 1 if all(x == 1 for x in self._est) else self.ipoc_step
        return unit

    def _jump(self, ipoc: int) -> bool:
        """An IPOC off the clock; True when the stream has carried on from it long enough (resync:
        the session starts anew there)."""
        if self._jump_last is not None and ipoc - self._jump_last == self.ipoc_step:
            self._jump_run += 1
        else:
            self._jump_run = 1
        self._jump_last = ipoc
        if self._jump_run < RESYNC_AFTER:
            return False
        self.reset_session()
        return True
