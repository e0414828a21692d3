"""The RSI client emulator on asyncio: the KR C4 side of the link, in software.

Every cycle (4 ms ``#IPO_FAST`` or 12 ms ``#IPO``), on absolute deadlines (no drift), woken by a
``timerfd`` on the event loop (:class:`ftsensor.looptimer.LoopTimer`: tens of microseconds late,
where asyncio's own timers wake up to a millisecond late):

1. the reply that arrived for the datagram sent a cycle ago, if its IPOC matches, goes to the
   controller model (:class:`~rsi_emulator.controller.RsiController`); none is a late packet;
2. the correction in force enters the cell (:class:`~rsi_emulator.cell.Cell`), which simulates
   robot and specimen on up to the next cycle (what AIPos shows);
3. the next ``<Rob>`` datagram, built from the SEND part of the same Ethernet config the
   server reads (RIst from the post-delayed flange pose, RSol, AIPos, Delay), leaves with
   IPOC advanced by ``ipoc_step``, from an ephemeral port.

Steps 1 and 2 are done when the reply comes, if it comes in time (:meth:`Emulator.take_reply`):
what the cycle then does with it is settled, and the cycle's datagram leaves at its deadline
with no simulation before it, as a KR C4's leaves on its tick. A reply that has not come by the
deadline is a late packet there, and the cycle does steps 1 and 2 itself. The reply is judged
by what has come at the tick, as a KR C4 judges it: one waiting in the socket is read there. A
tick the host held more than half a cycle late resumes from there (an overrun, counted): the
controller's clock, the cell's and the sensor's wait with it, and the next datagram has its
whole cycle to be answered.

Transport imperfections, each a setting: datagram loss (each direction), duplication,
reordering (a datagram held back and sent after the next), and send jitter (each datagram
leaves up to ``jitter_s`` after its deadline). The specimen's force feeds a simulated CAN
force sensor when a bus is given.
"""

from __future__ import annotations

import asyncio
import logging
import math
import random
import select
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ftsensor.looptimer import LoopTimer
from rthshil.base.stats import Histogram
from rthshil.model.multiscenario import MultiAxisScenario
from rthshil.model.period import DEFAULT_PERIOD, CommandPeriod
from rthshil.model.rotations import abc_rotation, kuka_abc_deg
from rthshil.model.scenario import Scenario
from rthshil.model.settings import ControllerImperfections
from rthshil.model.toolframe import AXIS_COMPONENT, ToolFrame
from rthshil.protocol.codec import Rejected, RobEncoder, SenDecoder
from rthshil.protocol.cycle import check_cycle_ms
from rthshil.protocol.ethernet import EthernetConfig
from rthshil.transfer.plant import CartesianMotion, JointMotion

from .cell import Cell
from .controller import AxisCorr, AxisCorrMon, PosCorr, PosCorrMon, RsiController, RsiStopped

log = logging.getLogger("rsi_emulator")


@dataclass(frozen=True)
class EmulatorSettings:
    server: tuple[str, int] = ("127.0.0.1", 49152)
    actuator: str = "ideal"
    actuator_options: dict = field(default_factory=dict)
    pre_delay_s: float = 0.016  # reply to motion, the protocol's cycle included
    post_delay_s: float = 0.016  # motion to RIst
    jitter_s: float = 0.0  # each datagram leaves up to this much after its deadline
    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    period: CommandPeriod = DEFAULT_PERIOD  # the RSI cycle (4 ms #IPO_FAST or 12 ms #IPO)
    ipoc_step: int | None = None  # IPOC advance per datagram; None: the cycle in ms (4 or 12), as a KR C4
    ipoc_start: int = 115_859_599
    timeout: int = 100
    timeout_mode: str = "consecutive"
    correction: str = "absolute"
    duration_s: float | None = None
    poscorr: PosCorr = field(default_factory=PosCorr)
    monitor: PosCorrMon = field(default_factory=PosCorrMon)
    axiscorr: AxisCorr = field(default_factory=AxisCorr)
    axismon: AxisCorrMon = field(default_factory=AxisCorrMon)
    seed: int = 1
    status_every_s: float = 1.0
    precise_timing: bool = False  # spin the last 1.5 ms to each deadline (the loop's timer wakes tens of us late)
    stall_s: float = 0.0  # every stall_every_s the controller stalls this long (then catches up its deadlines, a burst)
    # SEND values of a program running in RSI_MOVECORR that the models do not make (a driver that
    # scales by the override must not read 0 %): user tags of the SEND part, by tag
    signals: dict = field(default_factory=lambda: {"OvPro.R": 100.0, "ProgStatus.R": 3.0})
    stall_every_s: float = 1.0
    # the KR C4's own imperfections (varying processing delay, clock drift, start-pose error)
    controller: ControllerImperfections = field(default_factory=ControllerImperfections)
    tool: ToolFrame | None = None  # a tool between sensor and specimen: its weight on the sensor as the flange turns


class Emulator(asyncio.DatagramProtocol):
    def __init__(self, config: EthernetConfig, settings: EmulatorSettings,
                 scenario: Scenario | MultiAxisScenario | None = None,
                 status_stream=sys.stderr):  # None: no status lines
        s = settings
        self._tool = s.tool if s.tool is not None else ToolFrame()  # what hangs on the simulated sensor
        self._tool_offset = any(self._tool.sensor_offset_m)
        self._tool_turns = not np.array_equal(self._tool.rotation, np.eye(3))  # the sensor turned in the tool
        check_cycle_ms(s.period.cycle_ms, "cycle_ms")
        for name in ("loss", "duplicate", "reorder"):
            if not 0.0 <= getattr(s, name) < 1.0:
                raise ValueError(f"{name} is a probability in [0, 1)")
        for name in ("pre_delay_s", "post_delay_s", "jitter_s", "stall_s"):
            if not getattr(s, name) >= 0.0:
                raise ValueError(f"{name} must be zero or more, got {getattr(s, name)}")
        if not s.stall_every_s > 0 or s.timeout < 1:
            raise ValueError("stall_every_s must be positive and timeout at least 1 cycle")
        self.config = config
        self.settings = s
        self.cycle = s.period.cycle_s
        # the controller's cycle on the PC's clock: its own clock drifts against the PC's
        self.send_period_s = self.cycle * (1.0 + s.controller.clock_drift_ppm * 1e-6)
        self.ipoc_step = s.ipoc_step if s.ipoc_step is not None else s.period.ipoc_step
        self.space = config.correction_space()  # RKorr (Cartesian) or AK (axis) corrections
        motion = JointMotion if self.space == "axis" else CartesianMotion
        self.robot = motion(s.actuator, options=s.actuator_options, command_steps=s.period.steps)
        self._q0_deg = self.robot.joints_deg()  # the axis angles at RSI_ON
        self.cell = Cell(self.robot, s.pre_delay_s, s.post_delay_s, self.cycle, scenario,
                         controller=s.controller)
        self._axis_components = ([AXIS_COMPONENT[a] for a in scenario.axes]
                                 if isinstance(scenario, MultiAxisScenario) else [])
        self.controller = RsiController(config, s.correction, s.timeout, s.timeout_mode, s.poscorr, s.monitor,
                                        s.axiscorr, s.axismon)
        self.encoder = RobEncoder(config)
        self.decoder = SenDecoder(config)
        self._slots = {name: i for i, name in enumerate(self.encoder.slots)}
        self._values = [0.0] * len(self.encoder.slots)
        for tag, value in s.signals.items():  # constant: set once
            if tag in self._slots:
                self._values[self._slots[tag]] = value
        self.rng = random.Random(s.seed)
        self.status_stream = status_stream
        self.transport: asyncio.DatagramTransport | None = None
        self._fd = -1  # the socket's, to see at a tick whether a reply is waiting in it
        self._replies: dict[int, dict] = {}
        self._held_back: bytes | None = None
        self._ahead_error: Exception | None = None  # an error of the cycle's work done at its reply
        self._awaited: tuple[int, float] | None = None  # the datagram the next cycle wants answered: IPOC, its time
        self._decided: tuple[float, ...] | None = None  # the correction its reply put in force, when it came
        self.t_mono0 = time.monotonic()
        self.counters = {"sent": 0, "replies": 0, "matched": 0, "late": 0, "lost_out": 0, "lost_in": 0,
                         "duplicated": 0, "reordered": 0, "rejected_replies": 0, "type_mismatch": 0,
                         "read_at_tick": 0, "overruns": 0}
        self.overrun_s = 0.0  # how long the host held the emulated controller past its ticks, in all
        # a tick later than this resumes from where it is, the emulated world waiting with it (a
        # planned stall, stall_s, catches up instead: the burst a stalled controller sends)
        self.resync_after_s = self.cycle / 2 if s.stall_s == 0 else math.inf
        # send periods, bounded: |period - cycle| in 1 us bins, the longest, the first and last send
        self.jitter = Histogram(100_000)
        self.cycles_sent = 0
        self._t_first_send = self._t_last_send = None
        self.max_period_s = 0.0
        self.max_applied_step_mm = 0.0  # the largest change of the correction in force in one cycle
        self.stop_reason: str | None = None
        self.exit_code = 0
        self.stop_requested = False  # set from outside: RSI_OFF at the next cycle

    # -- wire ----------------------------------------------------------------------------------
    def connection_made(self, transport) -> None:  # type: ignore[override]
        self.transport = transport
        self._fd = transport.get_extra_info("socket").fileno()

    def _reply_waiting(self) -> bool:
        """A datagram is in the socket that the loop has not read yet."""
        return bool(select.select((self._fd,), (), (), 0.0)[0])  # select: sockets on every platform

    def datagram_received(self, data: bytes, addr) -> None:
        if self.settings.loss and self.rng.random() < self.settings.loss:
            self.counters["lost_in"] += 1
            return
        try:
            ipoc, typ, values = self.decoder.decode(data)
        except Rejected:
            self.counters["rejected_replies"] += 1
            return
        if typ != self.config.sentype:
            self.counters["type_mismatch"] += 1  # the controller ignores a reply of the wrong Type
            return
        self.counters["replies"] += 1
        awaited = self._awaited
        if awaited is not None and ipoc == awaited[0]:
            self._awaited = None
            self.take_reply(values, awaited[1])
        else:  # another datagram's (late, duplicated, reordered): the cycle sorts them out
            self._replies[ipoc] = values

    def take_reply(self, reply: dict, t_cycle: float) -> tuple[float, ...] | None:
        """The steps 1 and 2 (the module's) of the cycle at ``t_cycle`` (s) with its reply, done
        when the reply comes; returns the correction it puts in force. The cell is simulated up to
        the cycle after, the states those the cycle itself would work out, in the same order. An
        error (the controller stopping RSI, an arm with no inverse kinematics for the pose) is
        raised by that cycle, as if it had done the work (None here)."""
        if self._ahead_error is not None:
            return None
        try:
            correction = self._decided = self.controller.end_cycle(reply)
            self._simulate(t_cycle, correction)
        except Exception as exc:
            self._ahead_error = exc
            return None
        return correction

    def _simulate(self, t: float, correction: tuple[float, ...]) -> None:
        """Step 2 of the cycle at ``t`` (s): the correction in force from the datagram it answers,
        the cell simulated up to the next cycle."""
        self.cell.push_correction(t - self.send_period_s, correction[:6])
        self.cell.advance_to(t + self.send_period_s)

    def error_received(self, exc: Exception) -> None:
        pass  # ICMP port unreachable while the server is not up: the reply is simply late

    def _send(self, data: bytes) -> None:
        s, c = self.settings, self.counters
        if s.loss and self.rng.random() < s.loss:
            c["lost_out"] += 1
            return
        if s.reorder and self._held_back is None and self.rng.random() < s.reorder:
            self._held_back = data
            c["reordered"] += 1
            return
        self.transport.sendto(data)  # type: ignore[union-attr]
        c["sent"] += 1
        if s.duplicate and self.rng.random() < s.duplicate:
            self.transport.sendto(data)  # type: ignore[union-attr]
            c["duplicated"] += 1
        if self._held_back is not None and self._held_back is not data:
            self.transport.sendto(self._held_back)  # type: ignore[union-attr]
            self._held_back = None

    # -- the controller's cycle --------------------------------------------------------------------
    def build(self, ipoc: int, t: float, correction: tuple[float, ...]) -> bytes:
        """The <Rob> datagram at time ``t``: RIst from the post-delayed flange, RSol and ASPos the
        set-points (the RSI_ON pose plus the correction in force: Cartesian with RKorr, axis
        angles with AK), AIPos the actual joints."""
        start = self.robot.start_mm
        meas = self.cell.measured_offset_mm(t)
        axis = self.space == "axis"
        v, sl = self._values, self._slots
        for i, name in enumerate("XYZ"):
            if f"RIst.{name}" in sl:
                v[sl[f"RIst.{name}"]] = start[i] + meas[i]
            if f"RSol.{name}" in sl:
                v[sl[f"RSol.{name}"]] = start[i] + (0.0 if axis else correction[i])
        turned = meas[3:] if (meas[3] or meas[4] or meas[5]) else None
        abc = start[3:] if turned is None else self._turned_abc(turned)
        for i, name in enumerate("ABC"):
            if f"RIst.{name}" in sl:
                v[sl[f"RIst.{name}"]] = abc[i]
            if f"RSol.{name}" in sl:
                v[sl[f"RSol.{name}"]] = start[3 + i] + (0.0 if axis else correction[3 + i])
        joints = self.robot.joints_deg()
        for i in range(6):
            if f"AIPos.A{i + 1}" in sl:
                v[sl[f"AIPos.A{i + 1}"]] = joints[i]
            if f"ASPos.A{i + 1}" in sl:
                v[sl[f"ASPos.A{i + 1}"]] = (self._q0_deg[i] + correction[i]) if axis else joints[i]
        if "Delay.D" in sl:
            v[sl["Delay.D"]] = self.controller.late_total
        return self.encoder.encode(ipoc, v)

    def _turned_abc(self, turn_deg: tuple[float, ...]) -> tuple[float, float, float]:
        """RIst's A B C (deg) of the start orientation turned by ``turn_deg`` about the Base's axes."""
        turn = abc_rotation(*(math.radians(x) for x in turn_deg))
        return kuka_abc_deg(turn @ self.robot.r_start)

    async def run(self, server: tuple[str, int] | None = None) -> dict:
        """Send to ``server`` (HOST, PORT; default the settings') until RSI stops; the summary."""
        loop = asyncio.get_running_loop()
        s = self.settings
        self.transport, _ = await loop.create_datagram_endpoint(lambda: self, remote_addr=server or s.server)
        # the controller's tick: a timerfd on the loop, microseconds (asyncio's own timers wake when
        # epoll's millisecond timeout ends: up to 1 ms after the deadline, each cycle differently)
        timer = LoopTimer(loop)
        self.t_mono0 = time.monotonic()
        next_status = s.status_every_s
        k = 0
        ipoc = s.ipoc_start
        correction: tuple[float, ...] = (0.0,) * 6
        last_status = dict(sent=0, late=0)
        next_stall = s.stall_every_s
        try:
            self._send(self.build(ipoc, 0.0, correction))
            self._awaited = (ipoc, self.send_period_s)
            self._sent_at(time.monotonic())
            while True:
                k += 1
                t = k * self.send_period_s
                deadline = self.t_mono0 + t
                delay = deadline - time.monotonic()
                if s.precise_timing:
                    if delay > 1.5e-3:
                        await asyncio.sleep(delay - 1.5e-3)
                    while time.monotonic() < deadline:
                        pass
                elif delay > 0:
                    await timer.wait_until(deadline)
                else:
                    # late, let the loop run first: a controller behind its deadlines that caught
                    # up without yielding kept the server in its process from answering (every
                    # datagram of the burst late) and stalled it for the whole burst
                    await asyncio.sleep(0)
                behind = time.monotonic() - deadline
                if behind > self.resync_after_s:
                    # the host held the controller past its tick (a KR C4's never is): its clock
                    # resumes from now, and the cell's and the sensor's time with it, so the next
                    # datagram has its whole cycle to be answered, not the part the hold left
                    self.t_mono0 += behind
                    self.overrun_s += behind
                    self.counters["overruns"] += 1
                if self._decided is None and ipoc not in self._replies and self._reply_waiting():
                    # the reply is in the socket at the tick, as a KR C4 judges it, but the loop
                    # queued this tick before reading it (both came ready at one wake-up after a
                    # hold): two turns of the loop read it (the first still runs this task first)
                    await asyncio.sleep(0)
                    await asyncio.sleep(0)
                    if self._decided is not None or ipoc in self._replies:
                        self.counters["read_at_tick"] += 1
                # 1. the reply to the datagram of the previous cycle (taken when it came, or now)
                if self._ahead_error is not None:
                    raise self._ahead_error
                decided, self._decided, self._awaited = self._decided, None, None
                reply = self._replies.pop(ipoc, None)
                if self._replies:
                    self._replies = {i: r for i, r in self._replies.items() if i > ipoc}
                prev = correction
                if decided is not None:
                    self.counters["matched"] += 1
                    correction = decided
                else:
                    self.counters["late" if reply is None else "matched"] += 1
                    correction = self.controller.end_cycle(reply)
                n = 6 if self.space == "axis" else 3  # deg per joint, or mm
                step = max(abs(correction[i] - prev[i]) for i in range(n))
                if step > self.max_applied_step_mm:
                    self.max_applied_step_mm = step
                if s.stall_s > 0 and t >= next_stall:
                    next_stall += s.stall_every_s
                    time.sleep(s.stall_s)  # the whole controller process stalls, deadlines run on
                # 2. the cell: this correction is in force from the datagram it answers
                if decided is None:
                    self._simulate(t, correction)
                # 3. the next datagram; its reply, when it comes in time, is taken for cycle k + 1
                ipoc += self.ipoc_step
                data = self.build(ipoc, t, correction)
                self._awaited = (ipoc, (k + 1) * self.send_period_s)
                if s.jitter_s > 0:
                    timer.call_at(time.monotonic() + self.rng.uniform(0.0, s.jitter_s), self._send, data)
                else:
                    self._send(data)
                self._sent_at(time.monotonic())
                if t >= next_status and self.status_stream is not None:
                    next_status += s.status_every_s
                    c = self.counters
                    print(f"rsi-emulator: t {t:7.2f} s  cycles {k:6d}  late {c['late'] - last_status['late']:4d}/s  "
                          f"Delay {self.controller.late_total:5d}  correction Z {correction[2]:+8.3f} mm",
                          file=self.status_stream, flush=True)
                    last_status = dict(sent=c["sent"], late=c["late"])
                if s.duration_s is not None and t >= s.duration_s:
                    self.stop_reason = "RSI_OFF (duration reached)"
                    break
                if self.stop_requested:
                    self.stop_reason = "RSI_OFF (requested)"
                    break
        except RsiStopped as stop:
            self.stop_reason = stop.message
            self.exit_code = 2 if stop.error else 0
            if self.status_stream is not None:
                print(f"rsi-emulator: {stop.message}", file=self.status_stream, flush=True)
        finally:
            timer.close()
            if self.transport is not None:
                self.transport.close()
        return self.summary()

    def _sent_at(self, now: float) -> None:
        if self._t_last_send is not None:
            period = now - self._t_last_send
            self.jitter.add(round(abs(period - self.cycle) * 1e6))
            self.max_period_s = max(self.max_period_s, period)
        else:
            self._t_first_send = now
        self._t_last_send = now
        self.cycles_sent += 1

    def summary(self) -> dict:
        period = {}
        if self.cycles_sent > 2:
            mean = (self._t_last_send - self._t_first_send) / (self.cycles_sent - 1)  # type: ignore[operator]
            period = {"mean_ms": mean * 1e3, "p99_jitter_ms": self.jitter.percentiles((99,))["p99_us"] * 1e-3,
                      "max_ms": self.max_period_s * 1e3}
        return {"stop": self.stop_reason, "exit_code": self.exit_code, "cycles": self.cycles_sent,
                "overrun_ms": self.overrun_s * 1e3,
                "delay_reported": self.controller.late_total, "counters": dict(self.counters),
                "period": period, "max_applied_step_mm": self.max_applied_step_mm, "correction_mode": self.settings.correction, "actuator": self.settings.actuator,
                "pre_delay_ms": self.settings.pre_delay_s * 1e3, "post_delay_ms": self.settings.post_delay_s * 1e3,
                "message": self.controller.message,
                "max_offset": {"x_mm": self.cell.max_offset[0] * 1e3, "y_mm": self.cell.max_offset[1] * 1e3,
                               "z_mm": self.cell.max_offset[2] * 1e3, "a_deg": math.degrees(self.cell.max_offset[3]),
                               "b_deg": math.degrees(self.cell.max_offset[4]),
                               "c_deg": math.degrees(self.cell.max_offset[5])}
                if self.cell.multi is not None else None}

    def wrench(self) -> tuple[float, ...]:
        """The specimen's force on the sensor now (Fz: positive pulling the flange down). With a
        ``tool`` (or once the flange has turned) in the sensor's own axes: the specimen's pull,
        vertical in the base, turned with the flange, plus the tool's weight."""
        t = time.monotonic() - self.t_mono0
        if self.cell.multi is not None:
            return self.axes_wrench(self.cell.axis_forces_at(t))
        f = self.cell.force_at(t)
        if self.settings.tool is None and not self.robot.turned:
            return (0.0, 0.0, f, 0.0, 0.0, 0.0)
        frame = self._tool
        r_ts = frame.rotation
        r_bs = self.robot.orientation() @ r_ts  # base <- tool <- sensor
        f_t = r_ts @ (r_bs.T @ np.array([0.0, 0.0, -f]))  # the pull at the tool's origin, in the tool's axes
        m_t = np.cross(-np.asarray(frame.sensor_offset_m, dtype=float), f_t)  # about the sensor's origin
        w = np.concatenate([r_ts.T @ f_t, r_ts.T @ m_t]) + frame.weight_wrench(r_bs)
        return tuple(float(x) for x in w)

    def axes_wrench(self, forces) -> tuple[float, ...]:
        """A multi-axis cell's wrench on the sensor, in the sensor's own axes (the flange's turned
        with it; the tool's rotation, offset and weight when there is one): the specimen's force
        on each axis pulls the flange toward that axis' negative. In floats: the simulated sensor's
        thread asks at 1 kHz, holding the interpreter the server's thread waits on."""
        on = [0.0] * 6  # force and moment on the flange, Base axes, about the interface point
        for i, f in zip(self._axis_components, forces):
            on[i] = -float(f)
        frame = self._tool
        r_bs = self.robot.orientation()  # base <- tool <- sensor
        if self._tool_turns:
            r_bs = r_bs @ frame.rotation
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r_bs.tolist()
        f0, f1, f2, m0, m1, m2 = on
        w = [r00 * f0 + r10 * f1 + r20 * f2, r01 * f0 + r11 * f1 + r21 * f2, r02 * f0 + r12 * f1 + r22 * f2,
             r00 * m0 + r10 * m1 + r20 * m2, r01 * m0 + r11 * m1 + r21 * m2, r02 * m0 + r12 * m1 + r22 * m2]
        if self._tool_offset:  # the moment about the sensor's origin, not the tool's
            r_ts = frame.rotation
            w_f = np.array(w[:3])
            w[3:] = (np.array(w[3:]) + r_ts.T @ np.cross(-np.asarray(frame.sensor_offset_m, dtype=float),
                                                         r_ts @ w_f)).tolist()
        if frame.tool_mass_kg:
            w = [a + b for a, b in zip(w, frame.weight_wrench(r_bs).tolist())]
        return tuple(w)

