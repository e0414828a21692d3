"""Asyncio driver for a Net CAN OEM force/torque sensor on any python-can bus.

``FTSensor(bus, base_id=0x20)``: :meth:`~FTSensor.start` reads the sensor's identity (serial
number, firmware, counts per unit, unit codes, the calibration matrix) and starts polling the
gauges on an absolute schedule (1 kHz by default), each poll woken at its slot by a ``timerfd``
(:class:`~ftsensor.looptimer.LoopTimer`: asyncio's own timers wake up to a millisecond late, and a
poll that woke late had the next one due as soon as its reply came: polls in pairs 0.5 ms apart
with 1.8 ms between the pairs). Slots a busy or stalled loop kept the polling from are caught
up, a poll at once after each reply until the schedule is met again, never accumulated; more than
20 slots behind (a stall), the schedule starts afresh (``schedule_resyncs``). Skipping the missed
slots instead was tried: beside a loaded host it gave more stale force samples and late packets.
Each poll becomes a time-stamped :class:`Sample` in N and N m:

    FT = C (SG - bias) / [CPF, CPF, CPF, CPT, CPT, CPT]   (then unit codes -> SI)

A sample is *invalid* (its wrench NaN, never a silent zero) when the reply timed out, a
gauge is saturated (-32768 or +32767) or the status word reports an error; its ``flags``
say which. Counters (polls, replies, timeouts, errors, saturated, stray frames) and reply
latencies are kept. :meth:`~FTSensor.tare` averages N valid raw readings into a host-side
bias (the protocol has no bias command).

The protocol has no sequence numbers: a reply that comes after its request timed out would look
like the reply to the next request, a stale reading under a new time stamp. Two rules keep it out:
a reply frame stamped (by python-can: the kernel's receive time on SocketCAN) before the request
in flight left answers an older request, however late it reaches the driver; and after a timeout
the next request waits until the late reply has come or :data:`LATE_WAIT_S` has passed (a device
still busy with the old request would otherwise send its reply after the new one left). A late
reply is discarded and counted (``late_replies``).

Frames arrive through a ``can.Notifier`` given the event loop, which calls the driver's listener
(:meth:`~FTSensor.on_frame`) on that loop: on SocketCAN (and
:class:`~ftsensor.selectable.SelectableVirtualBus`) it reads the bus from the loop itself, on other
buses (python-can's virtual bus) from its thread, handing each frame to the loop. The listener
settles the request in flight at once; no task and no queue stand between the frame and the
request (at 1 kHz each reply frame through a queue and a task was another turn of the loop). The
same code runs on every bus with no change but the bus arguments.
"""

from __future__ import annotations

import asyncio
import enum
import logging
import math
import time
from dataclasses import dataclass

import can
import numpy as np

from . import protocol as p
from .looptimer import LoopTimer
from .protocol import Identity, Op

log = logging.getLogger("ftsensor")


class SampleFlag(enum.IntFlag):
    OK = 0
    TIMEOUT = 1
    SATURATED = 2
    STATUS_ERROR = 4
    STUCK_GAUGE = 8


@dataclass(frozen=True, slots=True)
class Sample:
    t: float  # monotonic time (s) at which the request left
    latency_s: float  # request to complete reply (s); NaN after a timeout
    wrench: tuple[float, float, float, float, float, float]  # Fx Fy Fz (N), Tx Ty Tz (N m)
    gauges: tuple[int, ...]
    status: int
    flags: SampleFlag

    @property
    def valid(self) -> bool:
        return self.flags == SampleFlag.OK


_NAN6 = (math.nan,) * 6
# after a request timed out, the longest wait for its late reply before the next request (the
# device answers in order: a reply it sends after the next request arrived would pass for its)
LATE_WAIT_S = 0.005
# a frame stamped this much before the request in flight left is the reply to an older one
STAMP_SLACK_S = 1e-4


class SensorTimeout(TimeoutError):
    """The sensor did not answer a request in time."""


class PollingStopped(SensorTimeout):
    """The polling task ended (an error in it), so no sample will come; the error is in the text."""


class FTSensor:
    """A polled force/torque sensor. Use ``async with FTSensor(bus) as sensor:`` or start/stop."""

    def __init__(
        self,
        bus: can.BusABC,
        base_id: int = 0x20,
        *,
        rate_hz: float = 1000.0,
        reply_timeout_s: float | None = None,
        identity_timeout_s: float = 0.1,
        history: int = 8192,
        stuck_after: int | None = 250,
    ):
        if not rate_hz > 0:
            raise ValueError("rate_hz must be positive")
        self.bus = bus
        self.base_id = base_id
        self.rate_hz = rate_hz
        self.period = 1.0 / rate_hz
        self.reply_timeout = reply_timeout_s if reply_timeout_s is not None else max(2.0 * self.period, 2e-3)
        self.identity_timeout = identity_timeout_s
        # A live strain-gauge ADC always toggles its last bits; a gauge that repeats the same
        # count for ``stuck_after`` readings in a row is taken as stuck (None: no check).
        self.stuck_after = stuck_after
        self._last_gauges: tuple[int, ...] = ()
        self._same = [0] * 6
        self.identity: Identity | None = None
        self.bias = np.zeros(6)
        self._matrix = np.eye(6)
        self._scale = np.ones(6)  # SI per count, per axis
        self._history: list[Sample | None] = [None] * history
        self._n = 0
        self.counters = {"polls": 0, "replies": 0, "timeouts": 0, "errors": 0, "saturated": 0,
                         "status_errors": 0, "stuck_gauge": 0, "stray_frames": 0, "late_replies": 0,
                         "schedule_resyncs": 0}
        # after a timeout no request leaves until the late reply has come (and been discarded) or
        # LATE_WAIT_S has passed: a reply never taken for the next request's
        self._late_owed = False
        self._late_came = asyncio.Event()
        self._latency = np.full(100_000, np.nan)
        self._lat_n = 0
        self._notifier: can.Notifier | None = None
        self._poll_task: asyncio.Task | None = None
        self._lock = asyncio.Lock()
        # the request in flight: the reply frames wanted, their future, the wall-clock time it left
        self._pending: tuple[dict[int, bytes | None], asyncio.Future, float] | None = None
        self._new_sample = asyncio.Event()
        self._polling = False
        self._gauge_request = can.Message(arbitration_id=p.can_id(base_id, Op.GAUGES), data=b"",
                                          is_extended_id=False)
        self._gauge_reply_id = p.can_id(base_id, Op.GAUGES)

    # -- life cycle ----------------------------------------------------------------------------
    async def start(self, poll: bool = True) -> Identity:
        loop = asyncio.get_running_loop()
        # with the loop given, the notifier calls on_frame on the loop, whichever way it reads the bus
        self._notifier = can.Notifier(self.bus, [self.on_frame], timeout=0.05, loop=loop)
        try:
            self.identity = await self.read_identity()
        except BaseException:
            await self.stop()
            raise
        if poll:
            self.start_polling()
        return self.identity

    async def stop(self) -> None:
        self._polling = False
        task = self._poll_task
        if task is not None:
            task.cancel()
            try:
                await task
            except (asyncio.CancelledError, Exception):
                pass
        self._poll_task = None
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None

    async def __aenter__(self) -> "FTSensor":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    # -- transactions ----------------------------------------------------------------------------
    def on_frame(self, msg: can.Message) -> None:
        """The notifier's listener (called on the event loop): a frame that answers the request in
        flight is kept, and the request settled once all its frames are in; any other is counted."""
        pending = self._pending
        # a frame on the bus before the request in flight left answers an older one (it came
        # late to us: a host that did not read in time); python-can stamps frames with the
        # wall clock (the kernel's receive time on SocketCAN, the send on the virtual bus)
        stale = pending is not None and 0.0 < msg.timestamp < pending[2] - STAMP_SLACK_S
        if pending is None or stale or msg.arbitration_id not in pending[0] or not msg.dlc:
            if (pending is None or stale) and msg.dlc and msg.arbitration_id == self._gauge_reply_id:
                self.counters["late_replies"] += 1  # a reply to a request that timed out: discarded
                self._late_came.set()
            else:
                self.counters["stray_frames"] += 1  # other devices, our own echo, a late reply's frames
            return
        wanted, fut, _ = pending
        wanted[msg.arbitration_id] = bytes(msg.data)
        if all(v is not None for v in wanted.values()) and not fut.done():
            fut.set_result(time.monotonic())

    async def transact(self, op: Op, arg: int | None, reply_ops: tuple[int, ...],
                       timeout_s: float) -> tuple[dict[int, bytes], float, float]:
        """Send one request; return ({reply op: data}, send time, reply time)."""
        async with self._lock:
            if self._late_owed:  # the last request timed out: let its late reply come and go first
                try:
                    async with asyncio.timeout(LATE_WAIT_S):
                        await self._late_came.wait()
                except TimeoutError:
                    pass  # it never came: lost
                self._late_owed = False
            ids = {p.can_id(self.base_id, r): None for r in reply_ops}
            fut: asyncio.Future = asyncio.get_running_loop().create_future()
            if op is Op.GAUGES:  # the 1 kHz request: built once (python-can copies on send)
                msg = self._gauge_request
            else:
                msg = can.Message(arbitration_id=p.can_id(self.base_id, op), data=p.request(op, arg),
                                  is_extended_id=False)
            t_send = time.monotonic()
            self._pending = (ids, fut, time.time())
            try:
                self.bus.send(msg)
                # asyncio.timeout, not wait_for: on 3.11 wait_for can swallow a cancellation
                # that coincides with the reply, and stop() would then wait forever.
                async with asyncio.timeout(timeout_s):
                    t_reply = await fut
            except TimeoutError:
                self._late_owed = True
                self._late_came.clear()
                raise SensorTimeout(f"no reply to {op.name} from base ID {self.base_id:#x}") from None
            except can.CanError as exc:
                self.counters["errors"] += 1
                raise SensorTimeout(f"bus error sending {op.name}: {exc}") from exc
            finally:
                self._pending = None
            return {p.split_id(k)[1]: v for k, v in ids.items()}, t_send, t_reply  # type: ignore[misc]

    async def _ask(self, op: Op, arg: int | None = None, reply_ops: tuple[int, ...] | None = None) -> dict[int, bytes]:
        replies, _, _ = await self.transact(op, arg, reply_ops or (op,), self.identity_timeout)
        return replies

    async def read_identity(self) -> Identity:
        serial = p.decode_serial((await self._ask(Op.SERIAL))[Op.SERIAL])
        firmware = p.decode_firmware((await self._ask(Op.FIRMWARE))[Op.FIRMWARE])
        cpf, cpt = p.decode_counts((await self._ask(Op.COUNTS_PER_UNIT))[Op.COUNTS_PER_UNIT])
        fu, tu = p.decode_units((await self._ask(Op.UNIT_CODES))[Op.UNIT_CODES])
        f_si, t_si = p.unit_factors(fu, tu)
        rows = []
        for r in range(6):
            rep = await self._ask(Op.MATRIX_ROW, r, (Op.MATRIX_ROW, Op.MATRIX_COLS_23, Op.MATRIX_COLS_45))
            rows.append(p.decode_matrix_row(rep[Op.MATRIX_ROW], rep[Op.MATRIX_COLS_23], rep[Op.MATRIX_COLS_45]))
        matrix = np.array(rows)
        if not np.all(np.isfinite(matrix)) or abs(np.linalg.det(matrix)) == 0.0:
            raise p.ProtocolError("the sensor's calibration matrix is not usable (non-finite or singular)")
        self._matrix = matrix
        self._scale = np.array([f_si / cpf] * 3 + [t_si / cpt] * 3)
        ident = Identity(serial, firmware, cpf, cpt, fu, tu, tuple(tuple(r) for r in rows))
        log.info("sensor %s firmware %s, CPF %d CPT %d", serial, ".".join(map(str, firmware)), cpf, cpt)
        return ident

    async def set_calibration(self, index: int) -> None:
        """Select calibration ``index`` and re-read the identity (matrix and counts may change)."""
        echo = p.decode_echo((await self._ask(Op.SET_CALIBRATION, index))[Op.SET_CALIBRATION])
        if echo != index:
            raise p.ProtocolError(f"sensor echoed calibration {echo}, asked for {index}")
        self.identity = await self.read_identity()

    async def adc_diagnostic(self, index: int) -> int:
        return p.decode_u16((await self._ask(Op.ADC_DIAGNOSTICS, index))[Op.ADC_DIAGNOSTICS])

    # -- gauges ------------------------------------------------------------------------------
    def to_wrench(self, gauges: np.ndarray | tuple[int, ...]) -> np.ndarray:
        """Wrench (N, N m) for raw gauge counts, with the present tare bias."""
        return self._matrix @ (np.asarray(gauges, dtype=float) - self.bias) * self._scale

    async def poll(self) -> Sample:
        """One gauge reading as a Sample (also stored in the history)."""
        self.counters["polls"] += 1
        try:
            replies, t_send, t_reply = await self.transact(Op.GAUGES, None, (Op.GAUGES, Op.GAUGES_2),
                                                           self.reply_timeout)
        except SensorTimeout:
            self.counters["timeouts"] += 1
            return self._store(Sample(time.monotonic() - self.reply_timeout, math.nan, _NAN6, (), 0,
                                      SampleFlag.TIMEOUT))
        self.counters["replies"] += 1
        try:
            status, gauges = p.decode_gauges(replies[Op.GAUGES], replies[Op.GAUGES_2])
        except p.ProtocolError:
            self.counters["errors"] += 1
            return self._store(Sample(t_send, t_reply - t_send, _NAN6, (), 0, SampleFlag.STATUS_ERROR))
        flags = SampleFlag.OK
        if status:
            flags |= SampleFlag.STATUS_ERROR
            self.counters["status_errors"] += 1
        if p.GAUGE_MIN in gauges or p.GAUGE_MAX in gauges:
            flags |= SampleFlag.SATURATED
            self.counters["saturated"] += 1
        if self.stuck_after and self._stuck(gauges):
            flags |= SampleFlag.STUCK_GAUGE
            self.counters["stuck_gauge"] += 1
        latency = t_reply - t_send
        self._latency[self._lat_n % len(self._latency)] = latency
        self._lat_n += 1
        wrench = _NAN6 if flags else tuple(self.to_wrench(gauges).tolist())
        return self._store(Sample(t_send, latency, wrench, gauges, status, flags))  # type: ignore[arg-type]

    def _stuck(self, gauges: tuple[int, ...]) -> bool:
        last, same = self._last_gauges, self._same
        stuck = False
        if last:
            for i in range(6):
                same[i] = same[i] + 1 if gauges[i] == last[i] else 0
                if same[i] >= self.stuck_after:  # type: ignore[operator]
                    stuck = True
        self._last_gauges = gauges
        return stuck

    def _store(self, s: Sample) -> Sample:
        self._history[self._n % len(self._history)] = s
        self._n += 1
        self._new_sample.set()
        return s

    def start_polling(self) -> None:
        """Start the absolute-schedule polling task (``start()`` does this by default)."""
        if self._poll_task is None:
            self._polling = True
            self._poll_task = asyncio.create_task(self._poll_loop(), name="ftsensor-poll")

    async def _poll_loop(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            timer: LoopTimer | None = LoopTimer(loop)
        except (OSError, AttributeError):  # no timerfd (not Linux): asyncio's timers, a millisecond coarse
            timer = None
        period = self.period
        t_next = time.monotonic()
        try:
            while self._polling:
                now = time.monotonic()
                if t_next > now:
                    if timer is None:
                        await asyncio.sleep(t_next - now)
                    else:
                        await timer.wait_until(t_next)
                await self.poll()
                t_next += period  # a slot already due (a late wake-up) is polled at once: caught up
                if time.monotonic() - t_next > 20 * period:  # far behind (a stall): start afresh
                    self.counters["schedule_resyncs"] += 1
                    t_next = time.monotonic()
        finally:
            if timer is not None:
                timer.close()

    async def wait_sample(self) -> Sample:
        """The next sample the polling produces; :class:`PollingStopped` if the polling has ended
        or ends before it (never a wait for a sample that cannot come)."""
        task = self._poll_task
        if task is None or task.done():
            raise PollingStopped(self._polling_end(task))
        self._new_sample.clear()
        waiter = asyncio.ensure_future(self._new_sample.wait())
        try:
            await asyncio.wait((waiter, task), return_when=asyncio.FIRST_COMPLETED)
        finally:
            waiter.cancel()
        if not self._new_sample.is_set():
            raise PollingStopped(self._polling_end(task))
        return self.latest  # type: ignore[return-value]

    @staticmethod
    def _polling_end(task: asyncio.Task | None) -> str:
        if task is None:
            return "the sensor is not being polled"
        if task.done() and not task.cancelled() and task.exception() is not None:
            return f"the sensor's polling stopped: {task.exception()!r}"
        return "the sensor's polling stopped"

    async def tare(self, n: int = 100, max_tries: int | None = None) -> np.ndarray:
        """Average ``n`` valid raw readings into the bias; returns it (counts)."""
        got: list[tuple[int, ...]] = []
        tries = 0
        limit = max_tries or 3 * n
        while len(got) < n:
            if tries >= limit:
                raise SensorTimeout(f"tare: only {len(got)} valid readings in {tries} tries")
            tries += 1
            s = await (self.wait_sample() if self._poll_task else self.poll())
            if s.valid:
                got.append(s.gauges)
        self.bias = np.mean(np.array(got, dtype=float), axis=0)
        return self.bias

    # -- what the rest of the system reads -------------------------------------------------------
    @property
    def latest(self) -> Sample | None:
        return self._history[(self._n - 1) % len(self._history)] if self._n else None

    def samples(self, last: int | None = None) -> list[Sample]:
        n = min(self._n, len(self._history))
        k = n if last is None else min(last, n)
        return [self._history[i % len(self._history)] for i in range(self._n - k, self._n)]  # type: ignore[misc]

    def sample_at(self, t: float) -> Sample | None:
        """The newest sample taken at or before monotonic time ``t`` (None if there is none)."""
        hist, cap = self._history, len(self._history)
        for i in range(self._n - 1, max(-1, self._n - cap - 1), -1):
            s = hist[i % cap]
            if s is not None and s.t <= t:
                return s
        return None

    def valid_sample_at(self, t: float, max_back: int = 256) -> Sample | None:
        """The newest *valid* sample taken at or before ``t`` (looking back ``max_back`` samples)."""
        hist, cap = self._history, len(self._history)
        for i in range(self._n - 1, max(-1, self._n - min(cap, max_back) - 1), -1):
            s = hist[i % cap]
            if s is not None and s.t <= t and s.flags == SampleFlag.OK:
                return s
        return None

    def latency_percentiles(self, qs: tuple[float, ...] = (50, 90, 99, 99.9)) -> dict[str, float]:
        """Reply latency (us): ``{"p50_us": ..., "max_us": ...}``; empty before the first reply."""
        n = min(self._lat_n, len(self._latency))
        if n == 0:
            return {}
        us = self._latency[:n] * 1e6
        out = {f"p{q:g}_us": float(v) for q, v in zip(qs, np.percentile(us, qs))}
        out["max_us"] = float(us.max())
        return out

    def summary(self) -> dict:
        """Counters and reply latency (what a run's summary reports of the sensor)."""
        return dict(self.counters) | {"latency": self.latency_percentiles()}
