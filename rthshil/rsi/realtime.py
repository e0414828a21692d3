"""Real-time set-up of the server process: each step is optional and reported, never required.

* ``SCHED_FIFO`` at a priority (needs CAP_SYS_NICE or an rtprio limit, see deploy/linux),
* CPU affinity (pin the server to an isolated core),
* ``mlockall`` (no page faults on the hot path; needs a memlock limit),
* garbage collection frozen while a trial runs (:func:`freeze_gc` / :func:`thaw_gc`).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os

MCL_CURRENT, MCL_FUTURE = 1, 2


def apply(priority: int | None = None, cpus: list[int] | None = None, lock_memory: bool = False) -> dict[str, str]:
    report: dict[str, str] = {}
    if priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            report["sched_fifo"] = f"ok, priority {priority}"
        except (PermissionError, OSError, AttributeError) as exc:
            report["sched_fifo"] = f"not applied: {exc}"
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


def freeze_gc() -> None:
    """Collect once, move every object to the permanent generation and stop the collector."""
    gc.collect()
    gc.freeze()
    gc.disable()


def thaw_gc() -> None:
    gc.unfreeze()
    gc.enable()
