"""Real-time set-up of the server process: each step is optional and reported, never required.

* ``SCHED_FIFO`` at a priority (needs CAP_SYS_NICE or an rtprio limit, see deploy/linux),
* a short scheduler slice (no privilege needed; Linux 6.12 or later): the normal policy stays, and
  the kernel's EEVDF scheduler lets a task that asked for a short slice run as soon as it wakes, in
  front of tasks on the default slice (a busy desktop, a build, a second run), instead of making it
  wait for their slices to end. Its CPU share is unchanged (figures in docs/rsi-server.md),
* CPU affinity (pin the server to an isolated core),
* ``mlockall`` (no page faults on the hot path; needs a memlock limit),
* garbage collection frozen while a trial runs (:func:`freeze_gc` / :func:`thaw_gc`).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import platform

MCL_CURRENT, MCL_FUTURE = 1, 2
SCHED_OTHER = 0
SLICE_MIN_US, SLICE_MAX_US = 100, 100_000  # the kernel's bounds for a custom slice
DEFAULT_SLICE_US = 100
# sched_setattr, sched_getattr (the C library has no wrapper for them)
_SCHED_ATTR_SYSCALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}


class _SchedAttr(ctypes.Structure):
    """``struct sched_attr`` as the kernel's first version of it (48 bytes)."""

    _fields_ = [("size", ctypes.c_uint32), ("sched_policy", ctypes.c_uint32), ("sched_flags", ctypes.c_uint64),
                ("sched_nice", ctypes.c_int32), ("sched_priority", ctypes.c_uint32),
                ("sched_runtime", ctypes.c_uint64), ("sched_deadline", ctypes.c_uint64),
                ("sched_period", ctypes.c_uint64)]


def check_slice_us(value: object, name: str) -> int:
    """A slice setting (us): 0 (the kernel's own) or SLICE_MIN_US..SLICE_MAX_US; else ValueError."""
    if isinstance(value, bool) or not isinstance(value, int) or not (
            value == 0 or SLICE_MIN_US <= value <= SLICE_MAX_US):
        raise ValueError(f"'{name}' must be 0 (the kernel's slice) or a whole number of microseconds from "
                         f"{SLICE_MIN_US} to {SLICE_MAX_US}, got {value!r}")
    return value


def apply(priority: int | None = None, cpus: list[int] | None = None, lock_memory: bool = False,
          slice_us: int = 0) -> dict[str, str]:
    """Each step asked for, for the calling thread (the event loop's) and the threads it starts
    after; what each did, or why not (``"not applied: ..."``). A FIFO priority that is applied
    makes a slice moot (SCHED_FIFO has none)."""
    report: dict[str, str] = {}
    if priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            report["sched_fifo"] = f"ok, priority {priority}"
        except (PermissionError, OSError, AttributeError) as exc:
            report["sched_fifo"] = f"not applied: {exc}"
    if slice_us:
        if report.get("sched_fifo", "").startswith("ok"):
            report["sched_slice"] = "not applied: SCHED_FIFO is in force (it has no slice)"
        else:
            report["sched_slice"] = short_slice(slice_us)
    if cpus:
        try:
            os.sched_setaffinity(0, set(cpus))
            report["cpu_affinity"] = f"ok, CPUs {sorted(cpus)}"
        except (OSError, ValueError, AttributeError) as exc:
            report["cpu_affinity"] = f"not applied: {exc}"
    if lock_memory:
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
                raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))
            report["mlockall"] = "ok"
        except OSError as exc:
            report["mlockall"] = f"not applied: {exc}"
    return report


def short_slice(slice_us: int) -> str:
    """Ask the kernel for a ``slice_us`` (us) slice on the normal policy, its nice value kept;
    read back to tell whether the kernel keeps it (Linux before 6.12 accepts and ignores it)."""
    check_slice_us(slice_us, "slice_us")
    numbers = _SCHED_ATTR_SYSCALLS.get(platform.machine())
    if numbers is None:
        return f"not applied: no sched_setattr number known for {platform.machine()}"
    set_nr, get_nr = numbers
    libc = ctypes.CDLL(None, use_errno=True)
    attr = _SchedAttr()
    if libc.syscall(get_nr, 0, ctypes.byref(attr), ctypes.sizeof(attr), 0) != 0:
        return f"not applied: sched_getattr: {os.strerror(ctypes.get_errno())}"
    if attr.sched_policy != SCHED_OTHER:
        return f"not applied: the thread is not on the normal policy (policy {attr.sched_policy})"
    attr.size = ctypes.sizeof(attr)
    attr.sched_flags = 0
    attr.sched_runtime = slice_us * 1000
    if libc.syscall(set_nr, 0, ctypes.byref(attr), 0) != 0:
        return f"not applied: sched_setattr: {os.strerror(ctypes.get_errno())}"
    back = _SchedAttr()
    libc.syscall(get_nr, 0, ctypes.byref(back), ctypes.sizeof(back), 0)
    if back.sched_runtime != slice_us * 1000:
        return "not applied: this kernel keeps no custom slice on the normal policy (Linux 6.12 and later do)"
    return f"ok, {slice_us} us"


def freeze_gc() -> None:
    """Collect once, move every object to the permanent generation and stop the collector."""
    gc.collect()
    gc.freeze()
    gc.disable()


def thaw_gc() -> None:
    gc.unfreeze()
    gc.enable()
