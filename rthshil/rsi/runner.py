"""The server runner: the one life cycle of an RSI server run, for ``serve``, ``loopback`` and
``bench latency``.

:class:`ServerRunner` binds the endpoint, freezes the garbage collector before the first
datagram (and again after a link loss thawed it), runs the housekeeping tick (every 50 ms: the
watchdog, draining the record ring to the listeners; once a second: the status line and the
listeners' ``on_second``), ends the run (the task finished and was answered with ``Stop`` for a
grace period, a duration, a caller's condition, SIGINT/SIGTERM), and whatever ends it, in its
``finally``: closes the socket, thaws the collector, hands the last rows to the listeners and
stops them. It returns the server's summary with how the run ended.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import signal
import socket
import time
from typing import Callable, Iterable

from ..base.config import ConfigError
from .listener import Listener
from .server import RsiServer

log = logging.getLogger("rthshil.runner")

TICK_S = 0.05


class ServerRunner:
    def __init__(self, server: RsiServer, host: str = "127.0.0.1", port: int = 0,
                 listeners: Iterable[Listener] = (), status_every_s: float = 1.0, status_log: bool = True,
                 device: str = "", handle_signals: bool = False):
        self.server = server
        self.host, self.port = host, port
        self.device = device
        self.starved_ticks = 0  # housekeeping ticks that came a watchdog period late: the host, not the robot
        self.gc_young_max_us = 0
        self.listeners: list[Listener] = list(listeners)
        self.status_every_s = status_every_s
        self.status_log = status_log
        self.transport: asyncio.DatagramTransport | None = None
        self.listener_errors = 0
        self.ended: str | None = None
        self._interrupt = asyncio.Event()
        self.handle_signals = handle_signals  # SIGINT/SIGTERM end the run with a summary, from start() on
        self._signals: list[int] = []

    async def start(self) -> int:
        """Bind the endpoint (port 0: an ephemeral one); returns the port. A port in use or an
        address that is not this host's is a :class:`ConfigError` naming it."""
        if self.transport is None:
            self._install_signals()
            await self._bind()
            self.server.freeze()  # before the first datagram
        return self.port

    def _install_signals(self) -> None:
        if self.handle_signals and not self._signals:
            loop = asyncio.get_running_loop()
            for sig in (signal.SIGINT, signal.SIGTERM):
                try:
                    loop.add_signal_handler(sig, self.interrupt)
                    self._signals.append(sig)
                except (NotImplementedError, RuntimeError):
                    pass

    def _remove_signals(self) -> None:
        loop = asyncio.get_running_loop()
        for sig in self._signals:
            loop.remove_signal_handler(sig)
        self._signals.clear()

    async def _bind(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            family = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_DGRAM)[0][0]
            sock = socket.socket(family, socket.SOCK_DGRAM)
        except (socket.gaierror, UnicodeError) as exc:
            raise ConfigError(f"listen address '{self.host}' does not resolve ({exc}): check --listen") from None
        try:
            if self.device:  # only the RSI network card (needs CAP_NET_RAW)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_BINDTODEVICE, self.device.encode())
            sock.bind((self.host, self.port))
        except OSError as exc:
            sock.close()
            what = f"{self.host}:{self.port}" + (f" on {self.device}" if self.device else "")
            raise ConfigError(f"cannot listen on {what}: {exc.strerror or exc} (a port in use, or an address "
                              "that is not this host's: check --listen / [server] listen, interface)") from None
        sock.setblocking(False)
        self.transport, _ = await loop.create_datagram_endpoint(lambda: self.server, sock=sock)
        self.server.raw_socket = sock
        self.server.peer = None
        self.port = sock.getsockname()[1]

    async def _rebind(self) -> None:
        """After a session ended (link lost, the robot's clock moved): a fresh socket on the same
        port, no longer connected to the robot's old port, so that a new RSI_ON is heard."""
        if self.transport is not None and self.server.peer is not None:
            self.transport.close()
            self.transport = None
            await asyncio.sleep(0)  # let the old transport close its socket
            try:
                await self._bind()
            except ConfigError as exc:
                self.server.fault = self.server.fault or f"could not listen again after the link loss: {exc}"

    def interrupt(self) -> None:
        """End the run at the next tick (what SIGINT and SIGTERM do)."""
        self._interrupt.set()

    async def run(self, duration_s: float | None = None, stop_when: Callable[[], bool] | None = None,
                  stop_when_finished: bool = True, stop_grace_s: float = 0.3, handle_signals: bool | None = None) -> dict:
        """Serve until the task finishes (then ``stop_grace_s`` of Stop replies, so that the
        controller's RSI_MOVECORR returns normally), ``duration_s`` passes, ``stop_when()`` is
        true, or an interrupt; returns the summary."""
        server = self.server
        if handle_signals is not None:
            self.handle_signals = handle_signals
        self._install_signals()
        try:
            await self.start()
            t0 = time.monotonic()
            next_status = t0 + self.status_every_s
            seen = 0
            finished_at: float | None = None
            tick = min(TICK_S, server.watchdog_s / 2)
            last_tick = time.monotonic()
            resyncs = server.counters.resyncs
            while True:
                await asyncio.sleep(tick)  # no wait_for: its timeout raises, and with GC frozen each raise leaks
                now = time.monotonic()
                if now - last_tick > tick + server.watchdog_s / 4:
                    # this tick came late: the host starved this process (and, in a loopback, the
                    # emulator in it). Datagrams may be waiting in the socket, so the watchdog
                    # judges the robot at the next tick, once they have been read
                    self.starved_ticks += 1
                elif server.check_watchdog(now) or server.counters.resyncs != resyncs:
                    resyncs = server.counters.resyncs
                    await self._rebind()
                last_tick = now
                if server.last_arrival is not None:
                    server.freeze()  # again after a link loss thawed it
                self._drain()
                self._collect_young()
                if now >= next_status:
                    next_status += self.status_every_s
                    seen = self._status(seen)
                if self._interrupt.is_set():
                    self.ended = "interrupted"
                    break
                if duration_s is not None and now - t0 >= duration_s:
                    self.ended = "duration"
                    break
                if stop_when is not None and stop_when():
                    self.ended = "stop condition"
                    break
                if stop_when_finished and server.task.finished:
                    finished_at = finished_at if finished_at is not None else now
                    if now - finished_at >= stop_grace_s:
                        self.ended = "task finished"
                        break
        except asyncio.CancelledError:
            self.ended = "cancelled"
            raise
        finally:
            self._remove_signals()
            self.close()
        return self.summary()

    def close(self) -> None:
        """Close the socket, thaw the collector, give the listeners the last rows and stop them.
        Idempotent: a harness calls it in its own ``finally`` in case :meth:`run` never ran."""
        if self.transport is not None:
            self.transport.close()
        self.server.thaw()
        self._drain()
        for listener in list(self.listeners):
            self._call(listener, "stop", listener.stop)
        self.listeners.clear()

    def summary(self) -> dict:
        return self.server.summary() | {"ended": self.ended, "listener_errors": self.listener_errors,
                                        "starved_ticks": self.starved_ticks, "gc_young_max_us": self.gc_young_max_us}

    # -- housekeeping ----------------------------------------------------------------------------
    def _collect_young(self) -> None:
        """Every housekeeping tick: collect the youngest generation. The collector is frozen for
        the run (no pause on the hot path), so reference cycles made since (asyncio's, the sensor
        driver's) would otherwise pile up. The pass costs about 0.4 us for each object made since
        the last one and still alive (the sensor driver's samples, 1000 a second, most of them):
        once a second it took 0.45 to 2.9 ms in a loopback, long enough to make a reply late; once
        a tick it is a twentieth of that (``gc_young_max_us`` in the summary)."""
        if self.server.gc_frozen:
            t0 = time.perf_counter_ns()
            gc.collect(0)
            us = (time.perf_counter_ns() - t0) // 1000
            self.gc_young_max_us = max(self.gc_young_max_us, us)

    def _drain(self) -> None:
        rows = self.server.ring.drain()
        if len(rows):
            for listener in list(self.listeners):
                self._call(listener, "on_rows", lambda: listener.on_rows(rows))
        for listener in list(self.listeners):
            self._call(listener, "on_tick", listener.on_tick)

    def _status(self, seen: int) -> int:
        server = self.server
        status = server.summary()
        for listener in list(self.listeners):
            self._call(listener, "on_second", lambda: listener.on_second(status))
        if self.status_log:
            c = server.counters
            log.info("cycles %d (+%d/s), rejected %d, foreign %d, gaps %d, robot late %d, clipped %d, "
                     "reply p99 %s us%s%s", c.replies, c.datagrams - seen, sum(c.rejected.values()), c.foreign,
                     c.ipoc_gaps, c.robot_late, c.clipped, status["latency"].get("p99_us"),
                     f", FAULT {status['fault']}" if status["fault"] else "",
                     f"; {status['link_hint']}" if status["link_hint"] else "")
        return server.counters.datagrams

    def _call(self, listener: Listener, method: str, call: Callable[[], None]) -> None:
        """``call()`` (``listener``'s ``method``); one that raises is counted, stopped and detached."""
        try:
            call()
        except Exception as exc:  # a listener must not end the run: count it and detach it
            self.listener_errors += 1
            log.error("listener %s failed in %s: %r; detached", type(listener).__name__, method, exc)
            if listener in self.listeners:
                self.listeners.remove(listener)
                if method != "stop":
                    self._call(listener, "stop", listener.stop)
