"""The monitor's own process (``rthshil monitor``): stepping aside from the real-time run, and the
page's life cycle."""

from __future__ import annotations

import asyncio
import os
import signal
import sys
import time

from .app import MonitorApp
from .replay import Replay


def step_aside(avoid_cpus: str | None, nice: int) -> dict:
    """Never compete with the real-time process this one was started from: normal scheduling
    (a SCHED_FIFO parent's policy is inherited), niceness ``nice``, and off its pinned CPUs."""
    report = {}
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            report["sched"] = "SCHED_OTHER (from the run's real-time policy)"
        report["nice"] = os.nice(max(0, nice) - os.nice(0))
    except (OSError, AttributeError) as exc:
        report["sched"] = f"unchanged: {exc}"
    if avoid_cpus:
        try:
            avoid = {int(c) for c in avoid_cpus.split(",") if c.strip()}
            free = set(range(os.cpu_count() or 1)) - avoid
            if free:
                os.sched_setaffinity(0, free)
                report["cpus"] = sorted(free)
        except (OSError, ValueError) as exc:
            report["cpus"] = f"unchanged: {exc}"
    return report


async def serve_page(host: str, port: int, token: str | None, server: tuple[str, int] | None, replay: Replay | None,
                     linger_s: float, token_file: str | None = None) -> int:
    """Serve the page until SIGINT/SIGTERM (a replay), or until the run has ended and ``linger_s``
    passed, or its process went silent for a minute (live); returns the exit code."""
    app = MonitorApp(host, port, token, server, replay)
    try:
        http_port = await app.start()
    except OSError as exc:
        print(f"rthshil monitor: cannot listen on {host}:{port}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"rthshil-monitor ready http={http_port} feed={app.feed_port or 0}", flush=True)
    shown = f"[{host}]" if ":" in host else host
    # one write: the run that started this process writes to the same stderr
    sys.stderr.write(f"rthshil monitor: http://{shown}:{http_port}/"
                     + (f" (replay of {replay.state.meta['record']})" if replay else "") + "\n")
    sys.stderr.flush()
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        if replay is not None:
            await stop.wait()
        else:
            last, seen = time.monotonic(), 0
            ended_at = None
            while not stop.is_set():
                await asyncio.sleep(0.2)
                now = time.monotonic()
                if app.state.feed["datagrams"] != seen:
                    seen, last = app.state.feed["datagrams"], now
                if app.ended.is_set():
                    ended_at = ended_at or now
                    if now - ended_at >= linger_s:
                        break
                elif now - last > max(60.0, linger_s):  # the run's process is gone without a word
                    break
    finally:
        await app.close()
        if token_file:  # the run's token is no use once its monitor is gone
            try:
                os.unlink(token_file)
            except OSError:
                pass
    return 0
