"""Microsecond wake-ups on an asyncio event loop: a Linux ``timerfd`` read with ``add_reader``.

asyncio's own timers (``call_at``, ``sleep``) wait in ``epoll`` with a timeout in whole
milliseconds: a callback due in 0.4 ms runs about 1 ms later. A simulated device that answers
after its turnaround and bus time (a few hundred microseconds) needs better than that.
:class:`LoopTimer` runs callbacks at their instants on ``time.monotonic()``'s clock
(``CLOCK_MONOTONIC``): a kernel timer armed at the earliest of them makes its descriptor
readable at that instant, and the loop wakes for it like for any other descriptor. Callbacks due
at once run in the order they were asked for.

The timer is Linux's (``timerfd_create``/``timerfd_settime`` through ``ctypes``; Python's
``os.timerfd_*`` came only in 3.13).
"""

from __future__ import annotations

import asyncio
import ctypes
import heapq
import itertools
import os
import time
from typing import Any, Callable

CLOCK_MONOTONIC = 1
TFD_NONBLOCK, TFD_CLOEXEC = os.O_NONBLOCK, os.O_CLOEXEC
TFD_TIMER_ABSTIME = 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


def _libc() -> ctypes.CDLL:
    libc = ctypes.CDLL(None, use_errno=True)
    libc.timerfd_create.argtypes = [ctypes.c_int, ctypes.c_int]
    libc.timerfd_settime.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Itimerspec),
                                     ctypes.POINTER(_Itimerspec)]
    return libc


class LoopTimer:
    """Callbacks at monotonic instants (s), run by ``loop``; :meth:`close` when done."""

    def __init__(self, loop: asyncio.AbstractEventLoop):
        self._c = _libc()
        fd = self._c.timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC)
        if fd < 0:
            err = ctypes.get_errno()
            raise OSError(err, f"timerfd_create: {os.strerror(err)}")
        self._fd = fd
        self._loop = loop
        self._due: list[tuple[float, int, Callable[..., None], tuple]] = []
        self._order = itertools.count()
        self._armed: float | None = None
        self._spec = _Itimerspec()  # reused: the timer is armed about once per reply, at 1 kHz
        self._spec_ref = ctypes.byref(self._spec)
        loop.add_reader(fd, self._fire)

    def call_at(self, when: float, callback: Callable[..., None], *args: Any) -> None:
        """Run ``callback(*args)`` on the loop at ``when`` (``time.monotonic()`` s), or at once if
        past (asyncio's ``call_at`` convention: no closure to make per call)."""
        heapq.heappush(self._due, (when, next(self._order), callback, args))
        if self._armed is None or when < self._armed:
            self._arm(when)

    def _arm(self, when: float) -> None:
        when = max(when, 1e-9)  # 0 would disarm it
        value = self._spec.it_value
        value.tv_sec = int(when)
        value.tv_nsec = int((when - int(when)) * 1e9)
        if self._c.timerfd_settime(self._fd, TFD_TIMER_ABSTIME, self._spec_ref, None) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f"timerfd_settime: {os.strerror(err)}")
        self._armed = when

    def _fire(self) -> None:
        try:
            os.read(self._fd, 8)
        except BlockingIOError:
            pass  # re-armed earlier since it became readable
        self._armed = None
        due = self._due
        now = time.monotonic()
        ready = []
        while due and due[0][0] <= now:
            ready.append(heapq.heappop(due))
        if due:
            self._arm(due[0][0])  # before the callbacks: one that raises does not stop the rest's timer
        for _, _, callback, args in ready:
            callback(*args)

    async def wait_until(self, when: float) -> None:
        """Return at ``when`` (``time.monotonic()`` s), at once if past: ``asyncio.sleep`` to the
        microsecond. A wait cancelled before its instant leaves a callback that does nothing."""
        slot = self._loop.create_future()
        self.call_at(when, _settle, slot)
        await slot

    @property
    def pending(self) -> int:
        return len(self._due)

    def close(self) -> None:
        """Stop: callbacks not yet run are dropped."""
        if self._fd >= 0:
            self._loop.remove_reader(self._fd)
            os.close(self._fd)
            self._fd = -1
            self._due.clear()


def _settle(slot: asyncio.Future) -> None:
    if not slot.done():  # cancelled: the wait was given up
        slot.set_result(None)
