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
import logging
import signal
import time
from typing import Callable, Iterable

from .listener import Listener
from .server import RsiServer

log = logging.getLogger("rthshil.runner")

TICK_S = 0.05


class ServerRunner:
    def __init__(self, server: RsiServer, host: str = "127.0.0.1", port: int = 0,
                 listeners: Iterable[Listener] = (), status_every_s: float = 1.0, status_log: bool = True):
        self.server = server
        self.host, self.port = host, port
        self.listeners: list[Listener] = list(listeners)
        self.status_every_s = status_every_s
        self.status_log = status_log
        self.transport: asyncio.DatagramTransport | None = None
        self.listener_errors = 0
        self.ended: str | None = None
        self._interrupt = asyncio.Event()

    def add_listener(self, listener: Listener) -> None:
        self.listeners.append(listener)

    async def start(self) -> int:
        """Bind the endpoint (port 0: an ephemeral one); returns the port."""
        if self.transport is None:
            loop = asyncio.get_running_loop()
            self.transport, _ = await loop.create_datagram_endpoint(lambda: self.server,
                                                                    local_addr=(self.host, self.port))
            self.port = self.transport.get_extra_info("sockname")[1]
            self.server.freeze()  # before the first datagram
        return self.port

    def interrupt(self) -> None:
        """End the run at the next tick (what SIGINT and SIGTERM do)."""
        self._interrupt.set()

    async def run(self, duration_s: float | None = None, stop_when: Callable[[], bool] | None = None,
                  stop_when_finished: bool = True, stop_grace_s: float = 0.3, handle_signals: bool = False) -> dict:
        """Serve until the task finishes (then ``stop_grace_s`` of Stop replies, so that the
        controller's RSI_MOVECORR returns normally), ``duration_s`` passes, ``stop_when()`` is
        true, or an interrupt; returns the summary."""
        server = self.server
        loop = asyncio.get_running_loop()
        signals: list[int] = []
        if handle_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                try:
                    loop.add_signal_handler(sig, self.interrupt)
                    signals.append(sig)
                except (NotImplementedError, RuntimeError):
                    pass
        try:
            await self.start()
            t0 = time.monotonic()
            next_status = t0 + self.status_every_s
            seen = 0
            finished_at: float | None = None
            tick = min(TICK_S, server.watchdog_s / 2)
            while True:
                try:
                    await asyncio.wait_for(self._interrupt.wait(), tick)
                except asyncio.TimeoutError:
                    pass
                now = time.monotonic()
                server.check_watchdog(now)
                if server.last_arrival is not None:
                    server.freeze()  # again after a link loss thawed it
                self._drain()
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
            for sig in signals:
                loop.remove_signal_handler(sig)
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
            self._call(listener, "stop")
        self.listeners.clear()

    def summary(self) -> dict:
        return self.server.summary() | {"ended": self.ended, "listener_errors": self.listener_errors}

    # -- housekeeping ----------------------------------------------------------------------------
    def _drain(self) -> None:
        rows = self.server.ring.drain()
        if len(rows):
            for listener in list(self.listeners):
                self._call(listener, "on_rows", rows)

    def _status(self, seen: int) -> int:
        server = self.server
        status = server.summary()
        for listener in list(self.listeners):
            self._call(listener, "on_second", status)
        if self.status_log:
            c = server.counters
            log.info("cycles %d (+%d/s), rejected %d, foreign %d, gaps %d, robot late %d, clipped %d, "
                     "reply p99 %s us%s", c.replies, c.datagrams - seen, sum(c.rejected.values()), c.foreign,
                     c.ipoc_gaps, c.robot_late, c.clipped, status["latency"].get("p99_us"),
                     f", FAULT {server.fault}" if server.fault else "")
        return server.counters.datagrams

    def _call(self, listener: Listener, method: str, *args) -> None:
        try:
            getattr(listener, method)(*args)
        except Exception as exc:  # a listener must not end the run: count it and detach it
            self.listener_errors += 1
            log.error("listener %s failed in %s: %r; detached", type(listener).__name__, method, exc)
            if listener in self.listeners:
                self.listeners.remove(listener)
                if method != "stop":
                    self._call(listener, "stop")
