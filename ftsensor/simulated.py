"""A simulated CAN force/torque sensor that answers the real protocol.

:class:`SimulatedSensor` is a device on a python-can bus: it receives requests and answers them
as the device would, so a real sensor can take its place with no change to the driver. It runs
in a thread of its own (:meth:`~SimulatedSensor.start`), or, on a bus with a file descriptor
(:class:`~ftsensor.selectable.SelectableVirtualBus`), on an event loop
(:meth:`~SimulatedSensor.serve_on`): no thread then waits for the interpreter, which matters in
a process that also runs the RSI server and the emulated robot (the emulated lab). The true
wrench comes from ``wrench()`` (N, N m) at the instant the gauges are sampled; it becomes gauge
counts through the inverse of a realistic, non-diagonal calibration matrix, plus per-gauge
offset and noise, rounded to 16 bits and saturated at the ends. Timing: each reply leaves after
the configured turnaround time plus the bit time of the request and reply frames at the
configured bitrate (python-can's virtual bus itself has no bit timing); each reply frame is
stamped with that instant. Faults can be injected: dropped replies, late replies, status error
bits, a stuck gauge.

Defaults model a 330 N / 30 N m sensor (the paper used a SCHUNK FTS 330/30) at 1 Mbit/s.
"""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import can
import numpy as np

from . import protocol as p
from .looptimer import LoopTimer
from .protocol import Op


@dataclass
class Faults:
    """Fault injection, changeable while the sensor runs."""

    drop_probability: float = 0.0  # of a gauge reply (both frames)
    drop_every: int = 0  # drop every n-th gauge reply (0: never)
    status_word: int = 0  # ORed into every gauge reply
    stuck_gauge: int | None = None  # index 0..5 of a gauge that no longer changes
    stuck_value: int | None = None  # its value (default: the value when it got stuck)
    late_every: int = 0  # every n-th gauge reply leaves late_s late (0: none); the device answers in order
    late_s: float = 0.0


def default_calibration(force_range_n: float = 330.0, torque_range_nm: float = 30.0,
                        counts_per_force: int = 1_000_000, counts_per_torque: int = 1_000_000,
                        seed: int = 7) -> np.ndarray:
    """A plausible 6x6 calibration matrix: full scale near 30 000 counts, with cross-talk.

    Real matrices are dense: every gauge responds to every load component. This one mixes
    the gauges by ``I + 0.2 R`` (R uniform in [-1, 1], seeded) and scales each row so that the
    rated load needs about 30 000 counts.
    """
    rng = np.random.default_rng(seed)
    mix = np.eye(6) + 0.2 * rng.uniform(-1.0, 1.0, (6, 6))
    scale = np.array([force_range_n * counts_per_force] * 3 + [torque_range_nm * counts_per_torque] * 3)
    return (scale / 30_000.0)[:, None] * mix


class SimulatedSensor:
    """A simulated Net CAN OEM sensor on ``bus`` at ``base_id``. ``start()`` / ``stop()``."""

    def __init__(
        self,
        bus: can.BusABC,
        base_id: int = 0x20,
        wrench: Callable[[], Sequence[float]] = lambda: (0.0,) * 6,
        *,
        serial: str = "FT33030S",
        firmware: tuple[int, int, int] = (2, 1, 1503),
        counts_per_force: int = 1_000_000,
        counts_per_torque: int = 1_000_000,
        calibration: np.ndarray | None = None,
        force_unit: int = 2,
        torque_unit: int = 3,
        noise_counts: float = 2.0,
        offset_counts: Sequence[float] | None = None,
        turnaround_s: float = 100e-6,
        bitrate: int = 1_000_000,
        seed: int = 1,
        faults: Faults | None = None,
    ):
        self.bus = bus
        self.base_id = base_id
        self.wrench = wrench
        self.serial = serial
        self.firmware = firmware
        self.cpf, self.cpt = counts_per_force, counts_per_torque
        self.matrix = (calibration if calibration is not None
                       else default_calibration(counts_per_force=counts_per_force,
                                                counts_per_torque=counts_per_torque))
        self.force_unit, self.torque_unit = force_unit, torque_unit
        f_si, t_si = p.unit_factors(force_unit, torque_unit)
        self._si = np.array([f_si] * 3 + [t_si] * 3)
        self._cpu = np.array([self.cpf] * 3 + [self.cpt] * 3, dtype=float)
        self._gauge_from_load = np.linalg.inv(self.matrix)
        self.noise = noise_counts
        self.offset = np.array(offset_counts if offset_counts is not None else [120, -85, 40, 15, -60, 95], float)
        self.turnaround = turnaround_s
        self.bitrate = bitrate
        self.faults = faults or Faults()
        self.calibration_index = 0
        self._rng = np.random.default_rng(seed)
        self._thread: threading.Thread | None = None
        self._timer: LoopTimer | None = None  # serving on a loop (serve_on)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._fd = -1
        self._last_leaves, self._last_stamp = 0.0, 0.0  # on a loop: when the last reply leaves (monotonic s), its stamp
        self._running = threading.Event()
        self._stuck: int | None = None
        self.requests = 0
        self.gauge_replies = 0
        self.dropped = 0

    # -- the device's physics -----------------------------------------------------------------
    def gauges_for(self, wrench_si: Sequence[float]) -> np.ndarray:
        """Gauge counts (int16, saturated) for a wrench in N and N m, with offset and noise."""
        load_units = np.asarray(wrench_si, dtype=float) / self._si
        ideal = self._gauge_from_load @ (load_units * self._cpu)
        raw = ideal + self.offset + (self._rng.normal(0.0, self.noise, 6) if self.noise else 0.0)
        g = np.clip(np.rint(raw), p.GAUGE_MIN, p.GAUGE_MAX).astype(int)
        f = self.faults
        if f.stuck_gauge is not None:
            if self._stuck is None:
                self._stuck = int(f.stuck_value if f.stuck_value is not None else g[f.stuck_gauge])
            g[f.stuck_gauge] = self._stuck
        else:
            self._stuck = None
        return g

    # -- the device's protocol ----------------------------------------------------------------
    @property
    def serving(self) -> bool:
        """Started, on its thread or on a loop."""
        return self._thread is not None or self._timer is not None

    def start(self) -> None:
        if self.serving:
            return
        self._running.set()
        self._thread = threading.Thread(target=self._serve, name=f"sim-ft-{self.base_id:#x}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._timer is not None:
            self._loop.remove_reader(self._fd)  # type: ignore[union-attr]
            self._timer.close()
            self._timer = None

    def __enter__(self) -> "SimulatedSensor":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def serve_on(self, loop: asyncio.AbstractEventLoop) -> None:
        """Answer from ``loop`` instead of a thread (the bus must have a file descriptor: a
        :class:`~ftsensor.selectable.SelectableVirtualBus`); each reply leaves at its instant
        (:class:`~ftsensor.looptimer.LoopTimer`: microseconds, not asyncio's milliseconds), in
        order. :meth:`stop` ends it."""
        if self.serving:
            return
        fd = self.bus.fileno()
        self._timer = LoopTimer(loop)
        self._loop, self._fd = loop, fd
        loop.add_reader(fd, self._on_request)

    def serve(self, loop: asyncio.AbstractEventLoop) -> str:
        """Answer from ``loop`` when the bus has a file descriptor (SocketCAN, a
        :class:`~ftsensor.selectable.SelectableVirtualBus`), else from a thread of its own; says
        which (``"loop"`` or ``"thread"``). :meth:`stop` ends either."""
        try:
            self.serve_on(loop)
        except NotImplementedError:  # python-can's bus without one (BusABC.fileno)
            self.start()
            return "thread"
        return "loop"

    def _on_request(self) -> None:
        while (msg := self.bus.recv(0)) is not None:
            reply = self._reply_to(msg)
            if reply is not None:
                leaves_at, frames = reply
                if leaves_at < self._last_leaves:  # the device answers in order: with the one before
                    for frame in frames:
                        frame.timestamp = self._last_stamp
                    leaves_at = self._last_leaves
                self._last_leaves, self._last_stamp = leaves_at, frames[-1].timestamp
                self._timer.call_at(leaves_at, self._send, frames)  # type: ignore[union-attr]

    def _serve(self) -> None:
        while self._running.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            reply = self._reply_to(msg)
            if reply is not None:
                self._sleep_until(reply[0])
                self._send(reply[1])

    def _send(self, frames: list[can.Message]) -> None:
        for frame in frames:
            self.bus.send(frame)

    def _reply_to(self, msg: can.Message) -> tuple[float, list[can.Message]] | None:
        """The reply frames to a request and the monotonic instant (s) they leave, or None."""
        if msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
            return None
        base, op = p.split_id(msg.arbitration_id)
        if base != self.base_id:
            return None
        t_rx, wall_rx = time.monotonic(), time.time()
        reply_base = self.base_id  # an echo of 'set base ID' still leaves on the old ID
        try:
            replies = self._answer(op, bytes(msg.data))
        except p.ProtocolError:
            return None  # the device ignores requests it cannot parse
        if not replies:
            return None
        # Bus time of the replies, then the device's turnaround since the request arrived.
        bits = sum(p.frame_bits(len(d)) for _, d in replies)
        late = self.faults.late_s if (op == Op.GAUGES and self.faults.late_every
                                      and self.gauge_replies % self.faults.late_every == 0) else 0.0
        leaves = self.turnaround + bits / self.bitrate + late
        # stamped with the instant the device puts them on the bus (wall clock, as python-can
        # stamps), not when the host got to send them: a busy host that delays the thread or the
        # loop delays the frames, never the device. A virtual bus keeps the stamp when created
        # with preserve_timestamps=True (the emulated lab's is); a real bus stamps on receipt
        return t_rx + leaves, [can.Message(timestamp=wall_rx + leaves, arbitration_id=p.can_id(reply_base, rop),
                                           data=data, is_extended_id=False) for rop, data in replies]

    @staticmethod
    def _sleep_until(deadline: float) -> None:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            time.sleep(left if left > 2e-4 else 0)

    def _answer(self, op: int, data: bytes) -> list[tuple[int, bytes]]:
        self.requests += 1
        if op == Op.GAUGES:
            if data:
                return []  # a response frame (same ID): not a request
            self.gauge_replies += 1
            f = self.faults
            if (f.drop_every and self.gauge_replies % f.drop_every == 0) or (
                f.drop_probability and self._rng.random() < f.drop_probability
            ):
                self.dropped += 1
                return []
            gauges = self.gauges_for(self.wrench())
            status = f.status_word
            if status:
                status |= 1 << 15
            a, b = p.encode_gauges(status, gauges)
            return [(Op.GAUGES, a), (Op.GAUGES_2, b)]
        if op == Op.MATRIX_ROW:
            if len(data) != 1 or data[0] > 5:
                return []
            a, b, c = p.encode_matrix_row(self.matrix[data[0]])
            return [(Op.MATRIX_ROW, a), (Op.MATRIX_COLS_23, b), (Op.MATRIX_COLS_45, c)]
        if data and op in (Op.SERIAL, Op.COUNTS_PER_UNIT, Op.UNIT_CODES, Op.FIRMWARE, Op.RESET):
            return []  # responses on the bus carry data; requests for these carry none
        if op == Op.SERIAL:
            return [(Op.SERIAL, p.encode_serial(self.serial))]
        if op == Op.COUNTS_PER_UNIT:
            return [(Op.COUNTS_PER_UNIT, p.encode_counts(self.cpf, self.cpt))]
        if op == Op.UNIT_CODES:
            return [(Op.UNIT_CODES, p.encode_units(self.force_unit, self.torque_unit))]
        if op == Op.FIRMWARE:
            return [(Op.FIRMWARE, p.encode_firmware(*self.firmware))]
        if op == Op.SET_CALIBRATION and len(data) == 1 and data[0] <= 15:
            self.calibration_index = data[0]
            return [(Op.SET_CALIBRATION, bytes([data[0]]))]
        if op == Op.ADC_DIAGNOSTICS and len(data) == 1:
            return [(Op.ADC_DIAGNOSTICS, p.encode_u16(2048 + data[0]))]
        if op == Op.SET_BAUD and len(data) == 1 and data[0] in p.BAUD_DIVISORS:
            return [(Op.SET_BAUD, bytes([data[0]]))]  # effective after a power cycle
        if op == Op.SET_BASE_ID and len(data) == 1 and data[0] <= 0x7F:
            reply = [(Op.SET_BASE_ID, bytes([data[0]]))]
            self.base_id = data[0]  # replies after this one use the new ID
            return reply
        return []  # reset (no reply) and anything unknown
