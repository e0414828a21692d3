"""The RSI server: answers the KR C4's ``<Rob>`` datagrams every cycle, on asyncio.

Per datagram (:meth:`RsiServer.datagram_received`, the hot path):

1. from the configured robot address only (others are counted and ignored), size-capped,
   parsed by the Ethernet config's SEND part (:class:`~rthshil.rsi.codec.RobDecoder`); a
   rejected datagram gets no reply and is counted by reason;
2. the robot's clock from IPOC differences in units of the configured cycle (``cycle_s``: the
   IPOC counts milliseconds, so 4 per datagram at ``#IPO_FAST``, 12 at ``#IPO``); a gap of k
   cycles is counted and handed to the task, whose integrator then catches up k cycles; an
   old or repeated IPOC is answered with the last correction and does not advance the task.
   The smallest step the stream shows is checked against the configured one: a robot running
   another cycle than the configuration says is a fault (Stop), not a silently slower model;
3. the task's correction is bounded (absolute, per axis; and per cycle, in step) before it
   leaves the PC; a fault (the task's, a non-finite correction) sets ``Stop``;
4. the reply, echoing the IPOC, goes to the sender's address and port; the reply latency
   (arrival to ``sendto``, monotonic ns) goes into a 1 us histogram; one record row (the
   task's :meth:`record_row` and the link's latency and flags) goes into a preallocated ring.

No logging and no file I/O on the hot path. Everything else runs on the housekeeping side
(:class:`~rthshil.rsi.runner.ServerRunner`): the watchdog, the status line, and the listeners
(:class:`~rthshil.rsi.listener.Listener`: the recorder, a monitor) that drain the ring.
"""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass, field
from typing import Callable

from ..record import FLAG_CLIPPED, FLAG_GAP, FLAG_STALE, FLAG_STOP, RowRing
from ..stats import Histogram
from . import realtime
from .codec import RobDecoder, Rejected, SenEncoder
from .cycle import DEFAULT_CYCLE_S, ipoc_step_of
from .ethernet import EthernetConfig
from .tasks import ZERO, Task

log = logging.getLogger("rthshil.server")

# datagrams after which the stream's IPOC step is compared with the configured one
STEP_CHECK_AFTER = 25


@dataclass(frozen=True)
class Limits:
    """Bounds on the correction sent (mm, deg), absolute from the RSI_ON pose and per cycle."""

    max_translation_mm: float = 50.0
    max_rotation_deg: float = 5.0
    max_step_mm: float = 0.5  # per cycle: 125 mm/s at 4 ms
    max_step_deg: float = 0.05


@dataclass
class Counters:
    datagrams: int = 0
    replies: int = 0
    foreign: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    ipoc_gaps: int = 0
    cycles_missed: int = 0
    stale_ipoc: int = 0
    robot_late: int = 0  # from the robot's Delay
    clipped: int = 0
    stops: int = 0
    watchdog: int = 0


class RsiServer(asyncio.DatagramProtocol):
    def __init__(self, config: EthernetConfig, task: Task, robot_host: str | None = "127.0.0.1",
                 limits: Limits = Limits(), cycle_s: float = DEFAULT_CYCLE_S, watchdog_s: float = 0.1,
                 message: str = "rthshil", freeze_gc: bool = True, ring_capacity: int = 8192,
                 clock_ns: Callable[[], int] = time.monotonic_ns):
        self.config = config
        self.task = task
        self.clock_ns = clock_ns  # arrival and reply times (monotonic ns); a test may inject its own
        self.robot_host = robot_host
        self.limits = limits
        self.cycle_s = cycle_s
        self.ipoc_step = ipoc_step_of(cycle_s)  # the configured IPOC advance per cycle
        self.stream_step: int | None = None  # the smallest positive advance the stream has shown
        self.watchdog_s = watchdog_s
        self.decoder = RobDecoder(config)
        self.encoder = SenEncoder(config)
        self.counters = Counters()
        self.latency = Histogram(100_000)  # reply latency, 1 us bins up to 100 ms
        self.ring = RowRing(ring_capacity)  # record rows, drained by the housekeeping side
        self._accepted = 0
        self.freeze_gc = freeze_gc
        self.transport: asyncio.DatagramTransport | None = None
        # the reply's values, in the RECEIVE part's order, and where each comes from
        tags = self.encoder.slots
        self._values: list = [0.0] * len(tags)
        self._corr_slots = [(i, "XYZABC".index(t[-1])) for i, t in enumerate(tags)
                            if t.startswith("RKorr.") and t[-1] in "XYZABC"]
        self._stop_slot = tags.index("Stop") if "Stop" in tags else None
        self._msg_slot = tags.index("DEF_EStr") if "DEF_EStr" in tags else None
        if self._msg_slot is not None:
            self._values[self._msg_slot] = message
        if self._stop_slot is not None:
            self._values[self._stop_slot] = False
        if not self._corr_slots:
            log.warning("%s: RECEIVE has no RKorr.X..C: corrections cannot be sent", config.path)
        self.reset_session()
        self.stop = False
        self.fault: str | None = None
        self._gc_frozen = False

    def reset_session(self) -> None:
        self.ipoc0: int | None = None
        self.last_ipoc: int | None = None
        self.last_arrival: float | None = None
        self.last_corr = list(ZERO)
        self.robot_time = 0.0
        self._last_delay: int | None = None

    # -- asyncio ---------------------------------------------------------------------------------
    def connection_made(self, transport) -> None:  # type: ignore[override]
        self.transport = transport

    def error_received(self, exc: Exception) -> None:
        self.counters.rejected["socket_error"] = self.counters.rejected.get("socket_error", 0) + 1

    def datagram_received(self, data: bytes, addr) -> None:  # the hot path
        t_ns = self.clock_ns()
        c = self.counters
        c.datagrams += 1
        if self.robot_host is not None and addr[0] != self.robot_host:
            c.foreign += 1
            return
        try:
            msg = self.decoder.decode(data)
        except Rejected as r:
            c.rejected[r.reason] = c.rejected.get(r.reason, 0) + 1
            return
        t_arrival = t_ns * 1e-9
        flags = 0
        ipoc = msg.ipoc
        cycles = 1
        stale = False
        if self.last_ipoc is None:
            self.ipoc0 = ipoc
        else:
            d = ipoc - self.last_ipoc
            if d <= 0:
                stale = True
                c.stale_ipoc += 1
                flags |= FLAG_STALE
            else:
                if self.stream_step is None or d < self.stream_step:
                    self.stream_step = d
                cycles = max(1, round(d / self.ipoc_step))
                if cycles > 1:
                    c.ipoc_gaps += 1
                    c.cycles_missed += cycles - 1
                    flags |= FLAG_GAP
        delay = msg.values.get("Delay")
        if isinstance(delay, int):
            if self._last_delay is not None and delay > self._last_delay:
                c.robot_late += delay - self._last_delay
            self._last_delay = delay
        if not stale:
            self.last_ipoc = ipoc
            self.last_arrival = t_arrival
            self.robot_time = (ipoc - self.ipoc0) / self.ipoc_step * self.cycle_s  # type: ignore[operator]
            self._accepted += 1
            if self._accepted == STEP_CHECK_AFTER and self.stream_step != self.ipoc_step and not self.fault:
                self.fault = (f"the robot's IPOC advances by {self.stream_step} per datagram, but the configured "
                              f"cycle is {self.cycle_s * 1e3:g} ms (IPOC step {self.ipoc_step}): set [server] "
                              "cycle_ms to the RSI_ON cycle (4 for #IPO_FAST, 12 for #IPO)")
                self.stop = True
            corr = ZERO
            if not self.stop:
                try:
                    corr = self.task.on_cycle(msg, self.robot_time, cycles, t_arrival)
                except Exception as exc:  # a task error must not end the loop: stop the robot
                    self.fault = f"task error: {exc!r}"
                    corr = self.last_corr
                if self.task.fault and not self.fault:
                    self.fault = self.task.fault
                if self.fault or self.task.finished:  # a finished task ends RSI_MOVECORR with Stop
                    self.stop = True
            else:
                corr = self.last_corr
            bounded, clipped = self._bound(corr)
            if clipped:
                c.clipped += 1
                flags |= FLAG_CLIPPED
            self.last_corr = bounded
        values = self._values
        for slot, axis in self._corr_slots:
            values[slot] = self.last_corr[axis]
        if self._stop_slot is not None:
            values[self._stop_slot] = self.stop
        if self.stop:
            c.stops += 1
            flags |= FLAG_STOP
        reply = self.encoder.encode(ipoc, values)
        self.transport.sendto(reply, addr)  # type: ignore[union-attr]
        c.replies += 1
        lat = self.clock_ns() - t_ns
        self.latency.add(lat // 1000)
        self.ring.put((ipoc, self.robot_time, *self.task.record_row(), lat * 1e-3, flags))

    def _bound(self, corr) -> tuple[list[float], bool]:
        lim = self.limits
        out = list(self.last_corr)
        clipped = False
        for axis in range(6):
            v = corr[axis]
            if axis < 3:
                cap, step = lim.max_translation_mm, lim.max_step_mm
            else:
                cap, step = lim.max_rotation_deg, lim.max_step_deg
            if v != v:  # NaN: keep the last value and stop
                self.fault = self.fault or "non-finite correction"
                self.stop = True
                clipped = True
                continue
            prev = self.last_corr[axis]
            target = min(cap, max(-cap, v))
            target = min(prev + step, max(prev - step, target))
            if target != v:
                clipped = True
            out[axis] = target
        return out, clipped

    # -- housekeeping (once a second, off the hot path) -----------------------------------------
    def check_watchdog(self, now: float) -> bool:
        if self.last_arrival is not None and now - self.last_arrival > self.watchdog_s:
            self.counters.watchdog += 1
            log.warning("no datagram for %.0f ms: link lost, the task is told, the session reset",
                        (now - self.last_arrival) * 1e3)
            self.task.on_link_lost()
            self.reset_session()
            self.thaw()
            return True
        return False

    def freeze(self) -> None:
        """Freeze the garbage collector (housekeeping calls this, never the hot path: the
        collection it starts with takes milliseconds)."""
        if self.freeze_gc and not self._gc_frozen:
            realtime.freeze_gc()
            self._gc_frozen = True

    def thaw(self) -> None:
        if self._gc_frozen:
            realtime.thaw_gc()
            self._gc_frozen = False

    def summary(self) -> dict:
        c = self.counters
        return {
            "datagrams": c.datagrams, "replies": c.replies, "foreign": c.foreign,
            "rejected": dict(c.rejected), "ipoc_gaps": c.ipoc_gaps, "cycles_missed": c.cycles_missed,
            "stale_ipoc": c.stale_ipoc, "robot_late_packets": c.robot_late, "clipped": c.clipped,
            "stop_replies": c.stops, "watchdog_trips": c.watchdog, "ipoc_step": self.ipoc_step,
            "stream_ipoc_step": self.stream_step, "record_overruns": self.ring.overruns,
            "fault": self.fault, "latency": self.latency.percentiles(), "task": self.task.summary(),
        }

