"""The RSI server: answers the KR C4's ``<Rob>`` datagrams every cycle, on asyncio.

Per datagram (:meth:`RsiServer.datagram_received`, the hot path):

1. from the configured robot address only (others are counted and ignored), size-capped,
   parsed by the Ethernet config's SEND part (:class:`~rthshil.rsi.codec.RobDecoder`); a
   rejected datagram gets no reply and is counted by reason;
2. the robot's clock (:class:`~rthshil.rsi.clock.RobotClock`) from IPOC differences in units of
   the configured cycle (the :class:`~rthshil.model.period.CommandPeriod`: the IPOC counts
   milliseconds, so 4 per datagram at ``#IPO_FAST``, 12 at ``#IPO``); a gap of k cycles is
   counted and handed to the task, whose integrator then catches up k cycles; an old or
   repeated IPOC is answered with the last correction and does not advance the task. A robot
   running another cycle than the configuration says is a fault (Stop);
3. what the robot reports is checked for plausibility, and the task's correction is bounded
   (absolute, per axis; and per cycle, in step) before it leaves the PC
   (:class:`~rthshil.rsi.limits.LimitGuard`); a fault (the task's, a non-finite correction)
   sets ``Stop``;
4. the reply, echoing the IPOC, goes to the sender's address and port; the reply latency
   (arrival to ``sendto``, monotonic ns) goes into a 1 us histogram; one record row (the
   task's :meth:`record_row` and the link's latency and flags) goes into a preallocated ring.

A task with work it can do before a datagram comes (:attr:`~rthshil.rsi.tasks.Task.ahead_s`:
the multi-axis ``rths`` task integrates the cycle's steps over the force samples already in)
is called that long before the next one is due (its robot time plus the arrivals' median
offset, :class:`~rthshil.rsi.arrival.ArrivalForecast`), on a microsecond timer of the loop
(:class:`ftsensor.looptimer.LoopTimer`); the datagram then takes or discards that work
(:meth:`Task.ahead`). A datagram that comes first cancels it; an error in it is one of the hot
path's (counted, the first kept) and stops the robot.

No logging and no file I/O on the hot path. Everything else runs on the housekeeping side
(:class:`~rthshil.rsi.runner.ServerRunner`): the watchdog, the status line, the operator's
actions (:class:`~rthshil.rsi.operator.OperatorChannel`), and the listeners
(:class:`~rthshil.rsi.listener.Listener`: the recorder, a monitor) that drain the ring.
"""

from __future__ import annotations

import asyncio
import logging
import math
import socket
import time
from dataclasses import dataclass, field
from typing import Callable

from ftsensor.looptimer import LoopTimer

from ..base.config import ConfigError
from ..base.stats import Histogram
from ..control.record import FLAG_CLIPPED, FLAG_GAP, FLAG_STALE, FLAG_STOP, RowRing
from ..model.period import DEFAULT_PERIOD, CommandPeriod
from ..protocol.codec import Rejected, RobDecoder, RobMessage, SenEncoder
from ..protocol.ethernet import EthernetConfig
from . import realtime
from .arrival import ArrivalForecast
from .clock import RobotClock
from .limits import LimitGuard
from .operator import OperatorChannel
from .settings import Limits
from .tasks import ZERO, Task

log = logging.getLogger("rthshil.server")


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
    delay_anomalies: int = 0  # a Delay that jumped by more than the cycles since the last datagram
    clipped: int = 0
    stops: int = 0
    watchdog: int = 0
    resyncs: int = 0  # the robot's clock moved for good (a new RSI session without a pause)
    connects: int = 0  # sessions in which the socket was connected to the robot (the kernel filters others)
    hot_path_errors: int = 0  # exceptions caught on the hot path (counted; the first is kept)


def require_channels(config: EthernetConfig, task: str, needs) -> None:
    """A task that needs a correction channel the config does not receive refuses to start,
    naming the element to add (or, on a config of axis corrections, the option that runs the
    task in joint space): never a silent run that moves nothing."""
    tags = config.receive_tags()
    missing = [t for t in needs if t not in tags]
    if missing:
        rows = "; ".join(f'<ELEMENT TAG="{t}" TYPE="DOUBLE" INDX="{"XYZABC".index(t[-1]) + 1}" HOLDON="1" />'
                         if t.startswith("RKorr.") else f'<ELEMENT TAG="{t}" TYPE="DOUBLE" HOLDON="1" />'
                         for t in missing)
        hint = ""
        if config.correction_space() == "axis" and any(t.startswith("RKorr.") for t in missing):
            hint = (f"; this config corrects axes (AK): run the {task} task in joint space instead"
                    + (" with --axes A1[,A2...]" if task == "sine" else ""))
        raise ConfigError(f"the {task} task corrects through {', '.join(missing)}, which the RECEIVE part of "
                          f"{config.path} does not list: add {rows} (and wire it to POSCORR in the signal flow){hint}")


def resolve_robot(host: str | None) -> str | None:
    """The robot's IPv4/IPv6 address for ``host`` (a name is resolved once, at start)."""
    if host is None:
        return None
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ConfigError(f"robot address '{host}' does not resolve ({exc}): check --robot / [server] robot") from None
    return infos[0][4][0]


class RsiServer(asyncio.DatagramProtocol):
    """The datagram path: decode, clock, plausibility, the task, the bound, the reply, the record."""

    def __init__(self, config: EthernetConfig, task: Task, robot_host: str | None = "127.0.0.1",
                 limits: Limits = Limits(), period: CommandPeriod = DEFAULT_PERIOD, watchdog_s: float = 0.1,
                 message: str = "rthshil", freeze_gc: bool = True, ring_capacity: int = 8192,
                 clock_ns: Callable[[], int] = time.monotonic_ns):
        if not (math.isfinite(watchdog_s) and watchdog_s > 0):
            raise ConfigError(f"the watchdog must be a positive time, got {watchdog_s!r} s")
        self.config = config
        self.task = task
        self.clock_ns = clock_ns  # arrival and reply times (monotonic ns); a test may inject its own
        self.robot_host = robot_host
        self.robot_ip = resolve_robot(robot_host)
        self.limits = limits
        self.period = period
        self.robot_clock = RobotClock(period, limits.max_catch_up_cycles)
        self.watchdog_s = watchdog_s
        self.decoder = RobDecoder(config)
        self.encoder = SenEncoder(config)
        self.counters = Counters()
        self.latency = Histogram(100_000)  # reply latency, 1 us bins up to 100 ms
        # record rows, drained by the housekeeping side: ipoc, t_s, the task's row, latency, flags
        # (a multi-axis task's row has five columns per axis)
        self.ring = RowRing(ring_capacity, columns=4 + len(task.record_row()))
        self.first_error: str | None = None
        self.freeze_gc = freeze_gc
        self.gc_frozen = False
        self.transport: asyncio.DatagramTransport | None = None
        self.raw_socket: socket.socket | None = None  # set by the runner: connected to the robot once known
        self.peer: tuple | None = None
        # the reply's values, in the RECEIVE part's order, and where each comes from
        tags = self.encoder.slots
        self._values: list = [0.0] * len(tags)
        # where the task's six values go: RKorr.X..C (mm, deg) or, for an axis task, AK.A1..A6 (deg)
        self.space = task.space
        if self.space == "axis":
            self._corr_slots = [(i, int(t[-1]) - 1) for i, t in enumerate(tags)
                                if t.startswith("AK.A") and t[-1] in "123456"]
        else:
            self._corr_slots = [(i, "XYZABC".index(t[-1])) for i, t in enumerate(tags)
                                if t.startswith("RKorr.") and t[-1] in "XYZABC"]
        self._stop_slot = tags.index("Stop") if "Stop" in tags else None
        self._msg_slot = tags.index("DEF_EStr") if "DEF_EStr" in tags else None
        if self._msg_slot is not None:
            self._values[self._msg_slot] = message
        if self._stop_slot is not None:
            self._values[self._stop_slot] = False
        require_channels(config, task.name, task.needs)
        self.guard = LimitGuard(limits, self.space, period)
        self.operator_channel = OperatorChannel(task)
        # when the next datagram should come (a task that works ahead), started afresh a cycle off
        self.arrivals = ArrivalForecast(reseed_s=self.period.cycle_s)
        self.reset_session()
        self.stop = False
        self.fault: str | None = None
        self._ahead_timer: LoopTimer | None = None  # made on the loop (connection_made) for a task that works ahead

    def reset_session(self) -> None:
        self.robot_clock.reset_session()
        self.guard.reset_session()
        self.last_arrival: float | None = None
        self.last_corr = list(ZERO)
        self._last_delay: int | None = None

    @property
    def robot_time(self) -> float:
        """The robot's time (s) since the session's first datagram, from its IPOC."""
        return self.robot_clock.robot_time

    @property
    def last_ipoc(self) -> int | None:
        return self.robot_clock.last_ipoc

    # -- asyncio ---------------------------------------------------------------------------------
    def connection_made(self, transport) -> None:  # type: ignore[override]
        self.transport = transport
        if self.task.ahead_s is not None and self._ahead_timer is None:
            self._ahead_timer = LoopTimer(asyncio.get_running_loop())

    def connection_lost(self, exc: Exception | None) -> None:
        if self._ahead_timer is not None:
            self._ahead_timer.close()
            self._ahead_timer = None

    def error_received(self, exc: Exception) -> None:
        self._count("socket_error")

    def _count(self, reason: str) -> None:
        r = self.counters.rejected
        r[reason] = r.get(reason, 0) + 1

    def datagram_received(self, data: bytes, addr) -> None:  # the hot path
        try:
            self._datagram(data, addr)
        except Exception as exc:  # never a traceback per datagram: counted, the first one kept
            self._hot_path_error(exc)

    def _hot_path_error(self, exc: Exception) -> None:
        self.counters.hot_path_errors += 1
        if self.first_error is None:
            self.first_error = repr(exc)[:300]

    def _datagram(self, data: bytes, addr) -> None:
        t_ns = self.clock_ns()
        c = self.counters
        c.datagrams += 1
        if self.robot_ip is not None and addr[0] != self.robot_ip:
            c.foreign += 1
            return
        try:
            msg = self.decoder.decode(data)
        except Rejected as r:
            self._count(r.reason)
            return
        ipoc = msg.ipoc
        clock = self.robot_clock
        wrong_cycle = clock.vote(ipoc)
        if wrong_cycle is not None and not self.fault:
            self.fault, self.stop = wrong_cycle, True
        kind, cycles = clock.classify(ipoc)
        stale = kind == "stale"
        flags = 0
        if stale:
            c.stale_ipoc += 1
            flags |= FLAG_STALE
        elif kind == "jump":  # rejected: not a whole number of cycles, or too far to integrate through
            self._count("ipoc_jump")
            return
        elif kind == "resync":  # the robot's clock moved for good: a new session from here
            self._count("ipoc_jump")
            c.resyncs += 1
            self.task.on_link_lost()
            self.reset_session()
        elif kind == "gap":
            c.ipoc_gaps += 1
            c.cycles_missed += cycles - 1
            flags |= FLAG_GAP
        if not stale:
            reason = self.guard.plausible(msg, cycles)
            if reason is not None:
                self._count(reason)
                self.task.on_rejected_measurement(reason)
                return
        if clock.last_ipoc is None:  # the session's first datagram: RSI_ON
            self._start_session(msg, addr)
        late = self._follow_delay(msg, cycles)
        if not stale:
            clock.accept(ipoc)
            self.last_arrival = t_ns * 1e-9
            corr = self._correction(msg, cycles, late)
            bounded, clipped, nonfinite = self.guard.bound(corr, self.last_corr)
            if nonfinite:  # NaN or inf: the last value kept, and stop
                self.fault = self.fault or "non-finite correction"
                self.stop = True
            if clipped:
                c.clipped += 1
                flags |= FLAG_CLIPPED
            self.last_corr = bounded
        self._reply(ipoc, addr, t_ns, flags)
        ahead_s = self.task.ahead_s
        if not stale and ahead_s is not None and self._ahead_timer is not None and not self.stop:
            forecast = self.arrivals
            forecast.seen(self.last_arrival, self.robot_time)  # type: ignore[arg-type]
            t_next = forecast.next_at(self.robot_time + self.period.cycle_s)
            if t_next is not None:
                self._ahead_timer.call_at(t_next - ahead_s, self._ahead, c.datagrams, t_next)

    def _ahead(self, datagrams: int, t_next: float) -> None:
        """The task's work ahead of the datagram expected at ``t_next``, unless one came since."""
        if datagrams != self.counters.datagrams or self.stop:
            return
        try:
            self.task.ahead(t_next)
        except Exception as exc:  # as on the hot path: counted, the first kept, and stop the robot
            self._hot_path_error(exc)
            self.fault = self.fault or f"task error: {exc!r}"
            self.stop = True

    def _correction(self, msg: RobMessage, cycles: int, late: int) -> list[float] | tuple[float, ...]:
        """The task's correction for this datagram; the last one once stopped (Stop is sent)."""
        if self.stop:
            return self.last_corr
        task = self.task
        try:
            corr = task.on_cycle(msg, self.robot_time, cycles, self.last_arrival, late)  # type: ignore[arg-type]
        except Exception as exc:  # a task error must not end the loop: stop the robot
            self.fault = self.fault or f"task error: {exc!r}"
            corr = self.last_corr
        if task.fault and not self.fault:
            self.fault = task.fault
        if self.fault or task.finished:  # a finished task ends RSI_MOVECORR with Stop
            self.stop = True
        return corr

    def _reply(self, ipoc: int, addr, t_ns: int, flags: int) -> None:
        values = self._values
        for slot, axis in self._corr_slots:
            values[slot] = self.last_corr[axis]
        if self._stop_slot is not None:
            values[self._stop_slot] = self.stop
        if self.stop:
            self.counters.stops += 1
            flags |= FLAG_STOP
        reply = self.encoder.encode(ipoc, values)
        self.transport.sendto(reply, addr)  # type: ignore[union-attr]
        self.counters.replies += 1
        lat = self.clock_ns() - t_ns
        self.latency.add(lat // 1000)
        flags |= self.operator_channel.take_mark()
        self.ring.put((ipoc, self.robot_time, *self.task.record_row(), lat * 1e-3, flags))
        try:  # what the task put off until its reply was sent (a trial's end)
            self.task.after_reply()
        except Exception as exc:  # as an error in on_cycle: stop the robot
            self.fault = self.fault or f"task error: {exc!r}"
            self.stop = True

    def _start_session(self, msg: RobMessage, addr) -> None:
        self.guard.start(msg)
        if self.raw_socket is not None and self.peer is None:
            try:  # from now on the kernel drops everything but the robot's datagrams
                self.raw_socket.connect(addr)
                self.peer = addr
                self.counters.connects += 1
            except OSError:
                self._count("connect_failed")

    def _follow_delay(self, msg: RobMessage, cycles: int) -> int:
        """The robot's late packets since its last datagram (its ``Delay`` count, where it sends one)."""
        delay = msg.values.get("Delay")
        late = 0
        if isinstance(delay, int):
            last = self._last_delay
            if last is not None and delay > last:
                if delay - last <= cycles + 1:
                    late = delay - last
                    self.counters.robot_late += late
                else:
                    self.counters.delay_anomalies += 1
                    return 0  # not a count the controller can have made in that time: not followed
            self._last_delay = delay
        return late

    # -- housekeeping (off the hot path) ------------------------------------------------------------
    def operator(self, action: str, source: str = "monitor") -> tuple[bool, str]:
        """An operator's action (:mod:`rthshil.rsi.operator`); returns (accepted, what happened)."""
        already = self.stop
        decision = self.operator_channel.act(action, source, already, self.robot_time, self.last_ipoc)
        if decision.stop:
            self.stop = True
            self.fault = self.fault or f"stopped by the operator ({source})"
        return decision.accepted, decision.what

    @property
    def operator_actions(self) -> list[dict]:
        return self.operator_channel.actions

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
        if self.freeze_gc and not self.gc_frozen:
            realtime.freeze_gc()
            self.gc_frozen = True

    def thaw(self) -> None:
        if self.gc_frozen:
            realtime.thaw_gc()
            self.gc_frozen = False

    @property
    def any_fault(self) -> str | None:
        """The server's fault, or the task's (a task that faults after the link is gone), or
        that the configured robot never spoke while others did."""
        hint = self.link_hint() if self.counters.replies == 0 else None
        return self.fault or self.task.fault or hint

    def link_hint(self) -> str | None:
        """What to check when the robot never spoke."""
        c = self.counters
        robot = c.datagrams - c.foreign
        if robot == 0 and c.foreign:
            return (f"0 datagrams from the configured robot {self.robot_host}; {c.foreign} from others: "
                    "check --robot / [server] robot")
        return None

    def summary(self) -> dict:
        c = self.counters
        clock = self.robot_clock
        return {
            "datagrams": c.datagrams, "replies": c.replies, "foreign": c.foreign,
            "rejected": dict(c.rejected), "ipoc_gaps": c.ipoc_gaps, "cycles_missed": c.cycles_missed,
            "stale_ipoc": c.stale_ipoc, "robot_late_packets": c.robot_late, "delay_anomalies": c.delay_anomalies,
            "clipped": c.clipped, "stop_replies": c.stops, "watchdog_trips": c.watchdog, "resyncs": c.resyncs,
            "hot_path_errors": c.hot_path_errors, "first_hot_path_error": self.first_error,
            "ipoc_step": clock.ipoc_step, "stream_ipoc_step": clock.stream_step,
            "ipoc_counts": "cycles" if clock.counts_cycles else "ms",
            "record_overruns": self.ring.overruns, "robot": self.robot_host, "peer": list(self.peer or ()) or None,
            "kernel_filtered_sessions": c.connects,
            "fault": self.any_fault, "link_hint": self.link_hint(), "latency": self.latency.percentiles(),
            "task": self.task.summary(), "operator_actions": list(self.operator_actions),
        }
