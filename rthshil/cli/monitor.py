"""``rthshil monitor``: the live page of a run (started by ``serve``/``loopback --monitor``), or the
same page over a recorded run (``--replay RECORD.csv``)."""

from __future__ import annotations

import argparse

from ..base.cliargs import existing_file, non_negative, number


def add_parser(sub) -> None:
    p = sub.add_parser("monitor", help="the browser monitor: live beside a run, or --replay RECORD.csv")
    p.add_argument("--replay", type=existing_file, metavar="RECORD.csv", help="show a recorded run, with a time slider")
    p.add_argument("--summary", type=existing_file, metavar="RUN.json", help="replay: the run's JSON for its exact trial figures")
    p.add_argument("--scenario", help="replay: the run's scenario, for the reference z_ref/F_ref")
    p.add_argument("--listen", default="127.0.0.1:8080", help="HOST:PORT of the page (default 127.0.0.1:8080)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow a non-local --listen address (the page is then visible on that network)")
    p.add_argument("--server", metavar="HOST:PORT", help="live: the run's feed socket (given by serve/loopback)")
    p.add_argument("--token-file", type=existing_file, help="live: the run's action token (written by serve/loopback)")
    p.add_argument("--linger-s", type=non_negative, default=30.0, help="live: keep serving this long after the run ends")
    p.add_argument("--avoid-cpus", help="CPUs the real-time process is pinned to (comma-separated): not these")
    p.add_argument("--nice", type=number(int, 0, 19), default=10, help="the monitor's niceness (default 10: below the run's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import asyncio

    from ..base.config import ConfigError
    from ..base.hostport import parse_host_port
    from ..monitor.launch import check_listen
    from ..monitor.process import serve_page, step_aside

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
            from ..model.scenario import load_scenario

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
    return asyncio.run(serve_page(host, port, token, server, replay, args.linger_s, args.token_file))
