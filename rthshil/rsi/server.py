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
import math
import socket
import time
from dataclasses import dataclass, field
from typing import Callable

from ..config import ConfigError
from ..record import FLAG_CLIPPED, FLAG_GAP, FLAG_HELD, FLAG_OPERATOR, FLAG_STALE, FLAG_STOP, RowRing
from ..stats import Histogram
from . import realtime
from .codec import RobDecoder, RobMessage, Rejected, SenEncoder
from .cycle import DEFAULT_CYCLE_S, ipoc_step_of
from .ethernet import EthernetConfig
from .tasks import ZERO, Task

log = logging.getLogger("rthshil.server")

# datagrams after which the stream's IPOC step is compared with the configured one
STEP_CHECK_AFTER = 25
# consecutive datagrams on a new IPOC clock before the server believes it (a new session)
RESYNC_AFTER = 5
# datagrams over which a session agrees whether its IPOC counts milliseconds or cycles
ESTABLISH_AFTER = 4


@dataclass(frozen=True)
class Limits:
    """Bounds on the correction sent (mm, deg), and on what the robot may plausibly report.

    The correction is bounded absolutely (from the RSI_ON pose) and per cycle against the
    correction the robot reports it has applied (``RSol`` minus its value at RSI_ON; the
    server's own last reply where the robot sends no RSol). A reported pose (``RIst``) further
    than ``workspace_mm`` from the RSI_ON pose, or moved faster than ``max_speed_mm_s`` (a KR16
    moves its flange at most about 2 m/s), is rejected and counted, and a trial that had one is
    never learned from. Every value is checked when loaded.
    """

    max_translation_mm: float = 50.0
    max_rotation_deg: float = 5.0
    max_step_mm: float = 0.5  # per cycle: 125 mm/s at 4 ms
    max_step_deg: float = 0.05
    workspace_mm: float = 100.0
    max_speed_mm_s: float = 2000.0
    max_axis_deg: float = 10.0  # axis corrections (AK): absolute, per axis, from the angles at RSI_ON
    max_axis_step_deg: float = 0.1  # per cycle: 25 deg/s at 4 ms
    max_catch_up_cycles: int = 25  # an IPOC gap of more cycles is not integrated through

    def __post_init__(self) -> None:
        for name in ("max_translation_mm", "max_rotation_deg", "max_step_mm", "max_step_deg", "workspace_mm",
                     "max_speed_mm_s", "max_axis_deg", "max_axis_step_deg"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"'limits.{name}' must be a positive number, got {v!r}")
        if self.max_step_mm > self.max_translation_mm:
            raise ConfigError(f"'limits.max_step_mm' ({self.max_step_mm:g}) must not exceed "
                              f"'limits.max_translation_mm' ({self.max_translation_mm:g})")
        if self.max_step_deg > self.max_rotation_deg:
            raise ConfigError(f"'limits.max_step_deg' ({self.max_step_deg:g}) must not exceed "
                              f"'limits.max_rotation_deg' ({self.max_rotation_deg:g})")
        if self.max_axis_step_deg > self.max_axis_deg:
            raise ConfigError(f"'limits.max_axis_step_deg' ({self.max_axis_step_deg:g}) must not exceed "
                              f"'limits.max_axis_deg' ({self.max_axis_deg:g})")
        if self.workspace_mm < self.max_translation_mm:
            raise ConfigError(f"'limits.workspace_mm' ({self.workspace_mm:g}) must be at least "
                              f"'limits.max_translation_mm' ({self.max_translation_mm:g})")
        if not 1 <= self.max_catch_up_cycles <= 1000:
            raise ConfigError(f"'limits.max_catch_up_cycles' must be 1..1000, got {self.max_catch_up_cycles}")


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
    naming the element to add: never a silent run that moves nothing."""
    tags = config.receive_tags()
    missing = [t for t in needs if t not in tags]
    if missing:
        rows = "; ".join(f'<ELEMENT TAG="{t}" TYPE="DOUBLE" INDX="{"XYZABC".index(t[-1]) + 1}" HOLDON="1" />'
                         for t in missing)
        raise ConfigError(f"the {task} task corrects through {', '.join(missing)}, which the RECEIVE part of "
                          f"{config.path} does not list: add {rows} (and wire it to POSCORR in the signal flow)")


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
    def __init__(self, config: EthernetConfig, task: Task, robot_host: str | None = "127.0.0.1",
                 limits: Limits = Limits(), cycle_s: float = DEFAULT_CYCLE_S, watchdog_s: float = 0.1,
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
        self.cycle_s = cycle_s
        self.ipoc_step = ipoc_step_of(cycle_s)  # the configured IPOC advance per cycle
        self.stream_step: int | None = None  # the advance the stream showed most in its first datagrams
        self.watchdog_s = watchdog_s
        self.decoder = RobDecoder(config)
        self.encoder = SenEncoder(config)
        self.counters = Counters()
        self.latency = Histogram(100_000)  # reply latency, 1 us bins up to 100 ms
        self.ring = RowRing(ring_capacity)  # record rows, drained by the housekeeping side
        self.first_error: str | None = None
        self.freeze_gc = freeze_gc
        self.transport: asyncio.DatagramTransport | None = None
        self.raw_socket: socket.socket | None = None  # set by the runner: connected to the robot once known
        self.peer: tuple | None = None
        self._seen = 0  # datagrams from the robot's address that parsed
        self._seen_last: int | None = None
        self._step_votes: dict[int, int] = {}
        # the reply's values, in the RECEIVE part's order, and where each comes from
        tags = self.encoder.slots
        self._values: list = [0.0] * len(tags)
        # where the task's six values go: RKorr.X..C (mm, deg) or, for an axis task, AK.A1..A6 (deg)
        self.space = getattr(task, "space", "cartesian")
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
        require_channels(config, task.name, getattr(task, "needs", ()))
        self._max_step_mm_per_cycle = limits.max_speed_mm_s * cycle_s
        self.reset_session()
        self.stop = False
        self.fault: str | None = None
        self._gc_frozen = False
        self.operator_actions: list[dict] = []  # what the operator did from the monitor, in order
        self._mark = 0  # record flags for the next row: an operator's action took effect

    def reset_session(self) -> None:
        self.ipoc0: int | None = None
        self.last_ipoc: int | None = None
        self.last_arrival: float | None = None
        self.last_corr = list(ZERO)
        self.robot_time = 0.0
        self._last_delay: int | None = None
        self._pose0: tuple[float, ...] | None = None  # RIst at RSI_ON (the session's first datagram)
        self._last_pose: tuple[float, ...] | None = None
        self._sol0: tuple[float, ...] | None = None  # RSol at RSI_ON: the applied correction is RSol - this
        self._applied: tuple[float, ...] | None = None
        self._jump_last: int | None = None
        self._jump_run = 0
        self._unit: int | None = None  # IPOC units per cycle, once agreed with the stream
        self._est: list[int] = []

    # -- asyncio ---------------------------------------------------------------------------------
    def connection_made(self, transport) -> None:  # type: ignore[override]
        self.transport = transport

    def error_received(self, exc: Exception) -> None:
        self._count("socket_error")

    def _count(self, reason: str) -> None:
        r = self.counters.rejected
        r[reason] = r.get(reason, 0) + 1

    def datagram_received(self, data: bytes, addr) -> None:  # the hot path
        try:
            self._datagram(data, addr)
        except Exception as exc:  # never a traceback per datagram: counted, the first one kept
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
        self._vote_step(ipoc)
        t_arrival = t_ns * 1e-9
        flags = 0
        cycles = 1
        stale = False
        if self.last_ipoc is not None:
            d = ipoc - self.last_ipoc
            if d <= 0:
                stale = True
                c.stale_ipoc += 1
                flags |= FLAG_STALE
            else:
                unit = self._unit if self._unit is not None else self._establish(d)
                cycles, rem = divmod(d, unit)
                if rem or cycles > self.limits.max_catch_up_cycles:
                    if not self._ipoc_jump(ipoc):
                        return  # rejected: not a whole number of cycles, or too far to integrate through
                    cycles = 1
                elif cycles > 1:
                    c.ipoc_gaps += 1
                    c.cycles_missed += cycles - 1
                    flags |= FLAG_GAP
        if not stale and not self._plausible(msg, cycles):
            return
        if self.last_ipoc is None:  # the session's first datagram: RSI_ON
            self._start_session(msg, addr)
        self._follow_delay(msg, cycles)
        if not stale:
            self._jump_run = 0
            self.last_ipoc = ipoc
            self.last_arrival = t_arrival
            self.robot_time = (ipoc - self.ipoc0) / (self._unit or self.ipoc_step) * self.cycle_s  # type: ignore[operator]
            corr = ZERO
            if not self.stop:
                try:
                    corr = self.task.on_cycle(msg, self.robot_time, cycles, t_arrival)
                except Exception as exc:  # a task error must not end the loop: stop the robot
                    self.fault = self.fault or f"task error: {exc!r}"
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
        if self._mark:
            flags |= self._mark
            self._mark &= FLAG_HELD  # the action's bit once, the hold's on every row while it lasts
        self.ring.put((ipoc, self.robot_time, *self.task.record_row(), lat * 1e-3, flags))

    # -- the robot's clock -------------------------------------------------------------------------
    def _establish(self, d: int) -> int:
        """The IPOC units per cycle, agreed over the session's first datagrams: a KR C4 counts
        milliseconds (the configured step); a stream that advances by exactly 1 every datagram
        counts cycles (the ROS and other simulators), and is run on the configured cycle time,
        said in the summary (``ipoc_counts``). Never decided by one datagram."""
        if d == 1 and self.ipoc_step != 1:
            self._est.append(1)
            unit = 1
        else:
            self._est.append(d)
            unit = self.ipoc_step
        if len(self._est) >= ESTABLISH_AFTER:
            self._unit = 1 if all(x == 1 for x in self._est) else self.ipoc_step
        return unit

    def _vote_step(self, ipoc: int) -> None:
        """The step the stream shows most over its first datagrams, against the configured one."""
        if self._seen_last is not None and self._seen < STEP_CHECK_AFTER:
            d = ipoc - self._seen_last
            if 0 < d < 1_000_000:
                self._step_votes[d] = self._step_votes.get(d, 0) + 1
        self._seen_last = ipoc
        self._seen += 1
        if self._seen == STEP_CHECK_AFTER and self._step_votes:
            self.stream_step = max(self._step_votes, key=self._step_votes.__getitem__)
            if self.stream_step == 1 and self._unit == 1:
                log.info("the robot's IPOC counts cycles, not ms: %g ms per step from [server] cycle_ms",
                         self.cycle_s * 1e3)
            elif self.stream_step != self.ipoc_step and not self.fault:
                self.fault = (f"the robot's IPOC advances by {self.stream_step} per datagram, but the configured "
                              f"cycle is {self.cycle_s * 1e3:g} ms (IPOC step {self.ipoc_step}): set [server] "
                              "cycle_ms to the RSI_ON cycle (4 for #IPO_FAST, 12 for #IPO)")
                self.stop = True

    def _ipoc_jump(self, ipoc: int) -> bool:
        """An IPOC off the robot's clock: rejected and counted. Only when the stream carries on
        from the new value for ``RESYNC_AFTER`` datagrams is it the robot's clock that moved (a
        new RSI session without a pause): the running trial is aborted, the session starts anew
        there. Returns True when this datagram starts the new session."""
        self._count("ipoc_jump")
        if self._jump_last is not None and ipoc - self._jump_last == self.ipoc_step:
            self._jump_run += 1
        else:
            self._jump_run = 1
        self._jump_last = ipoc
        if self._jump_run < RESYNC_AFTER:
            return False
        self.counters.resyncs += 1
        self.task.on_link_lost()
        self.reset_session()
        return True

    def _start_session(self, msg: RobMessage, addr) -> None:
        self.ipoc0 = msg.ipoc
        pose = msg.pose("RIst")
        self._pose0 = pose
        self._last_pose = pose
        sol = msg.pose("ASPos" if self.space == "axis" else "RSol")
        self._sol0 = sol
        self._applied = (0.0,) * 6 if sol is not None else None
        if self.raw_socket is not None and self.peer is None:
            try:  # from now on the kernel drops everything but the robot's datagrams
                self.raw_socket.connect(addr)
                self.peer = addr
                self.counters.connects += 1
            except OSError:
                self._count("connect_failed")

    def _follow_delay(self, msg: RobMessage, cycles: int) -> None:
        delay = msg.values.get("Delay")
        if isinstance(delay, int):
            last = self._last_delay
            if last is not None and delay > last:
                if delay - last <= cycles + 1:
                    self.counters.robot_late += delay - last
                else:
                    self.counters.delay_anomalies += 1
                    return  # not a count the controller can have made in that time: not followed
            self._last_delay = delay

    def _plausible(self, msg: RobMessage, cycles: int) -> bool:
        """RIst within the workspace and the robot's speed; RSol within the correction's reach."""
        pose = msg.pose("RIst")
        lim = self.limits
        if pose is not None:
            ref = self._pose0
            if ref is not None:
                if max(abs(pose[0] - ref[0]), abs(pose[1] - ref[1]), abs(pose[2] - ref[2])) > lim.workspace_mm:
                    return self._implausible("implausible_pose")
                last = self._last_pose
                reach = self._max_step_mm_per_cycle * cycles
                if max(abs(pose[0] - last[0]), abs(pose[1] - last[1]), abs(pose[2] - last[2])) > reach:  # type: ignore[index]
                    return self._implausible("implausible_speed")
            elif max(abs(pose[0]), abs(pose[1]), abs(pose[2])) > 1e5:  # beyond any robot's reach, in mm
                return self._implausible("implausible_pose")
        if self.space == "axis":
            sol = msg.pose("ASPos")
            if sol is not None and self._sol0 is not None:
                applied = tuple(a - b for a, b in zip(sol, self._sol0))
                if max(map(abs, applied)) > lim.max_axis_deg + lim.max_axis_step_deg:
                    return self._implausible("implausible_correction")
                self._applied = applied
        else:
            sol = msg.pose("RSol")
            if sol is not None and self._sol0 is not None:
                applied = (sol[0] - self._sol0[0], sol[1] - self._sol0[1], sol[2] - self._sol0[2])
                if max(abs(applied[0]), abs(applied[1]), abs(applied[2])) > lim.max_translation_mm + lim.max_step_mm:
                    return self._implausible("implausible_correction")
                self._applied = applied
        if pose is not None:
            self._last_pose = pose
        return True

    def _implausible(self, reason: str) -> bool:
        self._count(reason)
        self.task.on_rejected_measurement(reason)
        return False

    def _bound(self, corr) -> tuple[list[float], bool]:
        """Bound the correction absolutely and per cycle; the per-cycle step is measured from
        what the robot reports it applied (RSol), where it reports it."""
        lim = self.limits
        out = list(self.last_corr)
        applied = self._applied
        clipped = False
        axis_space = self.space == "axis"
        for axis in range(6):
            v = corr[axis]
            if axis_space:
                cap, step = lim.max_axis_deg, lim.max_axis_step_deg
                prev = applied[axis] if applied is not None else self.last_corr[axis]
            elif axis < 3:
                cap, step = lim.max_translation_mm, lim.max_step_mm
                prev = applied[axis] if applied is not None else self.last_corr[axis]
            else:
                cap, step = lim.max_rotation_deg, lim.max_step_deg
                prev = self.last_corr[axis]
            if not math.isfinite(v):  # NaN or inf: keep the last value and stop
                self.fault = self.fault or "non-finite correction"
                self.stop = True
                clipped = True
                continue
            target = min(cap, max(-cap, v))
            target = min(prev + step, max(prev - step, target))
            target = min(cap, max(-cap, target))
            if target != v:
                clipped = True
            out[axis] = target
        return out, clipped

    # -- housekeeping (off the hot path) ------------------------------------------------------------
    def operator(self, action: str, source: str = "monitor") -> tuple[bool, str]:
        """An operator's action: ``stop`` (Stop in the next reply: RSI_MOVECORR ends, the robot
        stops where it is), ``abort`` (the present trial, not learned from), ``hold`` /
        ``release`` (before the next trial). Called from housekeeping, never the hot path.
        Marks the next record row (flag 16; 32 while held), logs it and keeps it for the summary.
        Returns (accepted, what happened)."""
        task = self.task
        if action == "stop":
            already = self.stop
            self.stop = True
            self.fault = self.fault or f"stopped by the operator ({source})"
            if hasattr(task, "operator_stop"):
                task.operator_stop()  # the trial running is closed, not learned from
            ok, what = True, "Stop sent with every reply from now" + (" (it was already)" if already else "")
        elif action == "abort" and hasattr(task, "operator_abort"):
            what = task.operator_abort()
            ok = what.startswith("trial ")
        elif action in ("hold", "release") and hasattr(task, "operator_hold"):
            ok, what = True, task.operator_hold(action == "hold")
        elif action in ("abort", "hold", "release"):
            ok, what = False, f"the {task.name} task has no trials to {action}"
        else:
            ok, what = False, f"unknown action {action!r}"
        if ok:
            held = bool(getattr(getattr(task, "driver", None), "held", False))
            self._mark = FLAG_OPERATOR | (FLAG_HELD if held else 0)
        entry = {"action": action, "source": source, "accepted": ok, "what": what,
                 "robot_time_s": self.robot_time, "ipoc": self.last_ipoc}
        self.operator_actions.append(entry)
        (log.warning if ok else log.info)("operator %s from %s: %s", action, source, what)
        return ok, what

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
        return {
            "datagrams": c.datagrams, "replies": c.replies, "foreign": c.foreign,
            "rejected": dict(c.rejected), "ipoc_gaps": c.ipoc_gaps, "cycles_missed": c.cycles_missed,
            "stale_ipoc": c.stale_ipoc, "robot_late_packets": c.robot_late, "delay_anomalies": c.delay_anomalies,
            "clipped": c.clipped, "stop_replies": c.stops, "watchdog_trips": c.watchdog, "resyncs": c.resyncs,
            "hot_path_errors": c.hot_path_errors, "first_hot_path_error": self.first_error,
            "ipoc_step": self.ipoc_step, "stream_ipoc_step": self.stream_step,
            "ipoc_counts": "cycles" if self._unit == 1 and self.ipoc_step != 1 else "ms",
            "record_overruns": self.ring.overruns, "robot": self.robot_host, "peer": list(self.peer or ()) or None,
            "kernel_filtered_sessions": c.connects,
            "fault": self.any_fault, "link_hint": self.link_hint(), "latency": self.latency.percentiles(),
            "task": self.task.summary(), "operator_actions": list(self.operator_actions),
        }
