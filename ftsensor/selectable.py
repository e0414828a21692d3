"""python-can's virtual bus with a file descriptor, so that one event loop can serve both its ends.

python-can's :class:`~can.interfaces.virtual.VirtualBus` keeps each connection's frames in a
queue with no file descriptor. ``can.Notifier`` can therefore only read it from a thread of its
own, as the simulated sensor's device side must too: every poll then takes two thread hops, and
each hop waits for the interpreter while the event loop runs. In a process that also runs the RSI
server and the emulated robot (the emulated lab), the two threads took about a quarter of a core at
1 kHz, and the replies waited whenever the loop was busy.

:class:`SelectableVirtualBus` is the same bus (the same channels, the same frames: it and plain
virtual buses can share a channel) whose queue also counts its frames on a Linux ``eventfd``.
:meth:`~SelectableVirtualBus.fileno` gives that descriptor, so ``can.Notifier(bus, ..., loop=loop)``
reads it on the loop with ``add_reader``, as it reads SocketCAN: the driver runs as it does on a
real bus, and the simulated sensor can answer from the loop
(:meth:`ftsensor.SimulatedSensor.serve_on`).
"""

from __future__ import annotations

import os
import queue
import select

import can
from can.interfaces.virtual import VirtualBus, channels_lock


class _CountedQueue(queue.Queue):
    """A queue whose every frame put also counts one on an eventfd (a semaphore: one read, one frame)."""

    def __init__(self, fd: int, maxsize: int = 0):
        super().__init__(maxsize)
        self._fd = fd

    def put(self, item, block: bool = True, timeout: float | None = None) -> None:
        super().put(item, block, timeout)
        os.eventfd_write(self._fd, 1)


class SelectableVirtualBus(VirtualBus):
    """A python-can virtual bus whose received frames can be waited for with select/epoll."""

    def __init__(self, channel: str, **kwargs):
        super().__init__(channel=channel, **kwargs)
        self._efd = os.eventfd(0, os.EFD_SEMAPHORE | os.EFD_NONBLOCK | os.EFD_CLOEXEC)
        counted = _CountedQueue(self._efd, self.queue.maxsize)  # the bus's rx_queue_size kept
        with channels_lock:  # the connection's queue, swapped before any frame can reach it
            self.channel[self.channel.index(self.queue)] = counted
        self.queue = counted

    def fileno(self) -> int:
        return self._efd

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        self._check_if_open()
        if not self._take(timeout):
            return None, False
        return self.queue.get_nowait(), False

    def _take(self, timeout: float | None) -> bool:
        """One frame's count taken from the eventfd, waiting up to ``timeout`` s (None: for ever)."""
        try:
            os.eventfd_read(self._efd)
            return True
        except BlockingIOError:
            if timeout == 0:
                return False
        ready, _, _ = select.select([self._efd], [], [], timeout)
        if not ready:
            return False
        try:
            os.eventfd_read(self._efd)
            return True
        except BlockingIOError:  # another reader took it
            return False

    def shutdown(self) -> None:
        super().shutdown()
        if self._efd >= 0:
            os.close(self._efd)
            self._efd = -1
