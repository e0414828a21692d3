"""The real-time process's side of the monitor: a listener that publishes, and takes the
operator's actions.

:class:`MonitorFeed` is a :class:`~rthshil.rsi.listener.Listener`: it runs on the server's
housekeeping tick (every 50 ms), never on the datagram hot path. Each tick it sends the record
rows since the last one (``on_rows``), the trials that ended and the faults that appeared
(``on_tick``), packed by
:mod:`rthshil.monitor.wire` (no JSON, no HTTP here), and once a second the status. It sends with a
non-blocking ``send`` on a UDP socket connected to the monitor process: a full buffer or a gone
monitor drops the datagram, counted in ``dropped``; nothing ever waits for the monitor.

The same socket receives the operator's actions from the monitor. Each is checked against the
run's token (here again, not only in the monitor), applied through
:meth:`RsiServer.operator <rthshil.rsi.server.RsiServer.operator>` (which marks the record and
keeps it for the summary) and answered with an ``ACK``. At most :data:`MAX_ACTIONS_PER_TICK`
datagrams are read per tick; malformed ones and wrong tokens are counted.
"""

from __future__ import annotations

import logging
import math
import socket
import time

import numpy as np

from ..control.trials import PHASE_CODES
from ..rsi.listener import Listener
from ..rsi.multirths import MultiAxisRthsTask
from ..rsi.server import RsiServer
from . import wire
from .token import same_token

log = logging.getLogger("rthshil.monitor.feed")

MAX_ACTIONS_PER_TICK = 8
META_EVERY_S = 2.0  # the scenario and reference again, for a monitor (re)started late


class MonitorFeed(Listener):
    """Publish a server run to a monitor process at ``monitor`` (host, port) over UDP.

    ``sock`` is the feed's own socket, bound before the monitor process starts (the monitor is
    told its port and accepts nothing else); ``reference`` the trial's ``(z_ref, F_ref)`` at the
    command period, if the scenario has one.
    """

    def __init__(self, server: RsiServer, sock: socket.socket, monitor: tuple[str, int], token: str,
                 reference: tuple[np.ndarray, np.ndarray] | None = None, scenario: str = "",
                 clock=time.monotonic):
        self.server = server
        self.sock = sock
        sock.setblocking(False)
        sock.connect(monitor)  # the kernel now drops datagrams from anyone but the monitor
        self.token = token
        self.reference = reference
        self.scenario = scenario
        self.clock = clock
        self.seq = 0
        self.sent = 0
        self.dropped = 0  # datagrams the monitor never got from us (buffer full, monitor gone)
        self.rejected: dict[str, int] = {}  # control datagrams refused, by reason
        self._trials_sent = 0
        self._fault_sent: str | None = None
        self._stop_sent = False
        self._meta_at = -math.inf
        self.task = server.task
        self.cycle_s = server.period.cycle_s  # the command period, the task's too
        # a multi-axis run: its axes (the rows carry five physics columns for each)
        self.axes: tuple[str, ...] = server.task.axes if isinstance(server.task, MultiAxisRthsTask) else ()

    # -- sending ------------------------------------------------------------------------------------
    def _send(self, datagram: bytes) -> None:
        self.seq += 1
        try:
            self.sock.send(datagram)
            self.sent += 1
        except OSError:  # BlockingIOError (buffer full), ConnectionRefusedError (no monitor): never wait
            self.dropped += 1

    def _next_seq(self) -> int:
        return self.seq + 1

    def _meta(self) -> None:
        progress = self.task.progress()
        z_ref, f_ref = self.reference if self.reference is not None else (None, None)
        self._send(wire.meta(self._next_seq(), self.scenario or self.task.name, self.cycle_s,
                             progress.trials if progress is not None else 0,
                             progress.cycles_per_trial if progress is not None else 0, z_ref, f_ref, self.axes))

    def on_rows(self, rows: np.ndarray) -> None:
        per = wire.rows_per_datagram(rows.shape[1] if rows.ndim == 2 else 1)
        for i in range(0, len(rows), per):
            self._send(wire.rows(self._next_seq(), rows[i:i + per]))

    def on_tick(self) -> None:
        """Every tick, datagrams from the robot or not (an action before RSI_ON, after a link loss)."""
        now = self.clock()
        if now - self._meta_at >= META_EVERY_S:
            self._meta_at = now
            self._meta()
        self._trials()
        self._faults()
        self._actions()

    def _trials(self, closing: bool = False) -> None:
        """The trials not yet sent; ``closing`` (the run's end): a trial still closing closed first
        (every tick otherwise: the closing's parts run after the replies, not here at once)."""
        results = self.task.results if closing else self.task.results_made
        while self._trials_sent < len(results):
            r = results[self._trials_sent]
            self._trials_sent += 1
            d = r.as_dict()
            self._send(wire.trial(self._next_seq(), {k: float(v) for k, v in d.items()
                                                     if k in wire.TRIAL_FIELDS}, r.reason))
            if r.reason:
                self._send(wire.event(self._next_seq(), "info", f"trial {r.trial} aborted: {r.reason}"
                                      + (" (run again)" if r.repeated else "")))

    def _faults(self) -> None:
        server = self.server
        fault = server.any_fault
        if fault and fault != self._fault_sent:
            self._fault_sent = fault
            self._send(wire.event(self._next_seq(), "fault", fault))
        if server.stop and not self._stop_sent:
            self._stop_sent = True
            if fault:
                self._send(wire.event(self._next_seq(), "stop", f"Stop sent to the robot: {fault}"))
            else:
                self._send(wire.event(self._next_seq(), "info", "the task finished: Stop sent to end RSI_MOVECORR"))

    # -- the operator's actions -----------------------------------------------------------------
    def _refuse(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def _actions(self) -> None:
        for _ in range(MAX_ACTIONS_PER_TICK):
            try:
                data = self.sock.recv(wire.MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ECONNREFUSED reported for an earlier send: the monitor is gone
                continue
            try:
                msg = wire.decode(data, wire.MAGIC_CONTROL)
            except wire.WireError:
                self._refuse("malformed")
                continue
            if msg.kind != wire.ACTION:
                self._refuse("not an action")
                continue
            body = msg.body
            if not same_token(body["token"], self.token):  # type: ignore[index]
                self._refuse("bad token")
                self._send(wire.ack(self._next_seq(), body["request"], False, "refused: wrong token"))  # type: ignore[index]
                continue
            ok, what = self.server.operator(body["action"], "monitor")  # type: ignore[index]
            self._send(wire.ack(self._next_seq(), body["request"], ok, what))  # type: ignore[index]
            self._send(wire.event(self._next_seq(), "action", f"{body['action']}: {what}"  # type: ignore[index]
                                  + ("" if ok else " (refused)")))

    # -- once a second, and at the end -----------------------------------------------------------
    def on_second(self, status: dict) -> None:
        self._send(self._status(status))

    def _status(self, status: dict) -> bytes:
        server, task = self.server, self.task
        lat = status.get("latency", {})
        t = status.get("task", {})
        values = {k: status[k] for k in wire.STATUS_FIELDS if isinstance(status.get(k), (int, float))}
        values |= {
            "rejected": sum(status.get("rejected", {}).values()),
            "latency_p50_us": lat.get("p50_us", math.nan), "latency_p99_us": lat.get("p99_us", math.nan),
            "latency_max_us": lat.get("max_us", math.nan),
            "stop": float(server.stop), "feed_dropped": self.dropped, "robot_time_s": server.robot_time,
            "repeated_trials": t.get("repeated_trials", math.nan),
            "force_age_p99_us": t.get("force_age_us", {}).get("p99_us", math.nan),
        }
        site = t.get("site")
        if site:  # a site run: the client's trials and late steps (real time)
            values |= {"site_trials": site.get("trials", math.nan), "site_late_steps": site.get("late_steps", 0)}
        progress = task.progress()
        if progress is not None:
            values |= {"phase": PHASE_CODES[progress.phase], "trial": progress.trial, "trials": progress.trials,
                       "held": float(progress.held), "invalid_force_samples": progress.invalid_force_samples}
        sensor = task.sensor_status()
        for name in ("replies", "timeouts", "errors", "saturated", "status_errors", "stuck_gauge"):
            if name in sensor:
                values[f"sensor_{name}"] = sensor[name]
        if "status_word" in sensor:
            values["sensor_status_word"] = sensor["status_word"]
            values["sensor_flags"] = sensor["flags"]
        return wire.status(self._next_seq(), values, wire.latency_bins(server.latency.counts))

    def stop(self) -> None:
        try:
            self._faults()
            self._trials(closing=True)
            self._send(self._status(self.server.summary()))
            ended = self.server.any_fault
            self._send(wire.event(self._next_seq(), "end", f"run ended{f': {ended}' if ended else ''}"))
        finally:
            self.sock.close()

    def summary(self) -> dict:
        return {"sent": self.sent, "dropped": self.dropped, "rejected_actions": dict(self.rejected)}
