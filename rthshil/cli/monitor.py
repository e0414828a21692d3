"""``rthshil monitor``: the live page of a run (started by ``serve``/``loopback --monitor``), or the
same page over a recorded run (``--replay RECORD.csv``)."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub) -> None:
    p = sub.add_parser("monitor", help="the browser monitor: live beside a run, or --replay RECORD.csv")
    p.add_argument("--replay", metavar="RECORD.csv", help="show a recorded run, with a time slider")
    p.add_argument("--summary", metavar="RUN.json", help="replay: the run's JSON for its exact trial figures")
    p.add_argument("--scenario", help="replay: the run's scenario, for the reference z_ref/F_ref")
    p.add_argument("--listen", default="127.0.0.1:8080", help="HOST:PORT of the page (default 127.0.0.1:8080)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow a non-local --listen address (the page is then visible on that network)")
    p.add_argument("--server", metavar="HOST:PORT", help="live: the run's feed socket (given by serve/loopback)")
    p.add_argument("--token-file", help="live: the run's action token (written by serve/loopback)")
    p.add_argument("--linger-s", type=float, default=30.0, help="live: keep serving this long after the run ends")
    p.add_argument("--avoid-cpus", help="CPUs the real-time process is pinned to (comma-separated): not these")
    p.add_argument("--nice", type=int, default=10, help="the monitor's niceness (default 10: below the run's)")
    p.set_defaults(func=run)


def step_aside(avoid_cpus: str | None, nice: int) -> dict:
    """Never compete with the real-time process this one was started from: normal scheduling
    (a SCHED_FIFO parent's policy is inherited), niceness ``nice``, and off its pinned CPUs."""
    import os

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


def run(args: argparse.Namespace) -> int:
    import asyncio

    from ..config import ConfigError
    from ..hostport import parse_host_port
    from ..monitor.launch import check_listen

    host, port = check_listen(args.listen, args.allow_remote, "--listen", "--allow-remote")
    if args.replay and args.server:
        raise ConfigError("monitor: --replay or --server, not both")
    if not args.replay and not args.server:
        raise ConfigError("monitor: give --replay RECORD.csv; the live monitor is started by "
                          "rthshil serve/loopback --monitor HOST:PORT")
    if not args.linger_s >= 0:
        raise ConfigError(f"--linger-s must be zero or more seconds, got {args.linger_s}")
    token = None
    replay = None
    server = None
    if args.replay:
        from ..monitor.replay import Replay

        scenario = None
        if args.scenario:
            from ..scenario import load_scenario

            scenario = load_scenario(args.scenario)
        replay = Replay(args.replay, args.summary, scenario)
    else:
        server = parse_host_port(args.server, None, "--server")
        if not args.token_file:
            raise ConfigError("monitor --server needs --token-file: actions need the run's token")
        from ..monitor.token import read_token

        try:
            token = read_token(args.token_file)
        except OSError as exc:
            raise ConfigError(f"--token-file {args.token_file}: {exc.strerror}") from None
    if server is not None:
        step_aside(args.avoid_cpus, args.nice)
    return asyncio.run(_serve(host, port, token, server, replay, args.linger_s, args.token_file))


async def _serve(host, port, token, server, replay, linger_s: float, token_file: str | None = None) -> int:
    import asyncio
    import os
    import signal
    import time

    from ..monitor.app import MonitorApp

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
