"""``rthshil bench``: benchmarks that print JSON (virtual, actuators, rsi, latency, sensor, nonlinearity,
soak, substructure, sweep, opensees). The benchmarks themselves are :mod:`rthshil.bench`."""

from __future__ import annotations

import argparse
import sys

from ..base.cliargs import count, non_negative, number, output_file, output_folder, positive
from ..base.config import ConfigError
from ..base.hostport import parse_host_port
from ..base.jsonfile import write_json
from .common import (
    add_cycle_arg,
    add_motion_model_arg,
    check_actuators,
    is_arm,
    options_for,
    period_from_args,
)


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks that print JSON")
    p.add_argument("what", choices=("virtual", "actuators", "rsi", "latency", "sensor", "nonlinearity", "soak",
                                    "substructure", "sweep", "opensees"))
    p.add_argument("--dofs", default="10,500,1000", type=sizes, help="substructure: the shear buildings' sizes")
    p.add_argument("--minutes", type=positive, default=10.0, help="soak: how long the emulated experiment runs")
    p.add_argument("--datagrams", type=count, default=None,
                   help="rsi: datagrams sent at 4 ms (2500; with --axes 6 10000, a p99 of 100 replies per lane)")
    p.add_argument("--monitor", action="store_true",
                   help="rsi: without and with the browser monitor attached and --pages pages open")
    p.add_argument("--axes", type=int, choices=(6,),
                   help="rsi: the rths hot path with one axis and with six, alternately (p99_ratio_six_to_one)")
    p.add_argument("--pages", type=count, default=2, help="rsi --monitor: pages watching (headless Chromium)")
    p.add_argument("--rounds", type=count, default=3, help="rsi --monitor: runs without and with, alternating")
    p.add_argument("--realtime-priority", type=number(int, 1, 99), metavar="N",
                   help="rsi --monitor, rsi --axes 6: run the servers at SCHED_FIFO N, as deploy/rthshil.toml "
                        "does (80), the client one below")
    p.add_argument("--target", help="latency: the KR C4's address and the port to listen on, ROBOT[:PORT]")
    p.add_argument("--emulate", action="store_true", help="latency: run against the emulator")
    add_motion_model_arg(p)
    add_cycle_arg(p)
    p.add_argument("--pre-delay-ms", type=non_negative, default=16.0)
    p.add_argument("--post-delay-ms", type=non_negative, default=16.0)
    p.add_argument("--duration", type=positive, default=None,
                   help="latency: seconds of sine (90); sensor: seconds of polling per run (10)")
    p.add_argument("--expect-ms", type=non_negative, default=32.0)
    p.add_argument("--tolerance-ms", type=positive, default=2.0)
    p.add_argument("--plots", type=output_folder, help="latency: folder for the commanded-vs-measured figure")
    p.add_argument("--scenario", default="kist-table1", help="soak, virtual: the scenario")
    p.add_argument("--actuator", help="virtual: default second-order; latency: default ideal; soak: default kr16")
    p.add_argument("--delay-ms", type=non_negative, default=10.0)
    p.add_argument("--trials", type=count, default=20)
    p.add_argument("--repeat", type=count, default=3,
                   help="virtual, nonlinearity, sensor: runs; the best (and median) is reported")
    p.add_argument("--json", type=output_file, help="result file (default: stdout)")
    p.set_defaults(func=run)


def sizes(text: str) -> tuple[int, ...]:
    """``10,500,1000``: model sizes, each a whole number of 1 or more."""
    return tuple(count(d.strip()) for d in text.split(","))


def _transfer(args: argparse.Namespace, actuator: str, pre_ms: float, post_ms: float):
    from ..transfer.settings import TransferSettings

    opts = options_for(actuator, args) if is_arm(actuator) else {}
    return TransferSettings(pre_ms * 1e-3, post_ms * 1e-3, actuator, opts)


def run(args: argparse.Namespace) -> int:
    period = period_from_args(args)
    if args.what == "soak":
        from ..bench.soak import run as bench_soak
        from ..model.scenario import load_scenario
        actuator = check_actuators(args.actuator or "kr16")[0]
        out = bench_soak(load_scenario(args.scenario), _transfer(args, actuator, args.delay_ms, args.delay_ms),
                         args.minutes, period, progress=lambda line: print(line, file=sys.stderr))
        write_json(args.json, out)
        print(f"soak: {out['trials_done']}/{out['trials_planned']} trials, fault {out['fault']}, RSS slope "
              f"{out['rss_slope_after_warmup_kb_per_s']:.2f} kB/s after warm-up, late {out['late_packets']}: "
              f"{out['verdict']}", file=sys.stderr)
        return 0 if out["verdict"] == "PASS" else 1
    if args.what == "latency":
        from ..bench.latency import run as bench_latency

        if bool(args.target) == bool(args.emulate):
            raise ConfigError("bench latency takes either --target ROBOT[:PORT] (a real KR C4) or --emulate")
        actuator = check_actuators(args.actuator or "ideal")[0]
        robot, port = parse_host_port(args.target, 49152, "--target") if args.target else ("127.0.0.1", 0)
        emulated = _transfer(args, actuator, args.pre_delay_ms, args.post_delay_ms) if args.emulate else None
        out = bench_latency(args.duration or 90.0, robot, port, emulated, period, args.expect_ms, args.tolerance_ms,
                            args.plots)
        write_json(args.json, out)
        axes = ", ".join(f"{k} {v['delay_ms']:.2f} ms" for k, v in out["axes"].items())
        print(f"total delay {out['estimated_delay_ms']:.2f} ms ({axes}); {out['packets']} packets, lost "
              f"{out['lost']}, late {out['late']}; expected {args.expect_ms:g} +- {args.tolerance_ms:g} ms: "
              f"{out['verdict']}", file=sys.stderr)
        return 0 if out["verdict"] == "PASS" else 1
    if args.what == "sensor":
        from ..bench.sensor import run as bench_sensor

        out = bench_sensor(args.duration or 10.0, args.repeat)
        write_json(args.json, out)
        for fault in out["faults"]:
            print(f"bench sensor: {fault}", file=sys.stderr)
        if out["cpu_us_per_poll_median"] is not None:
            print(f"sensor: {out['cpu_us_per_poll_median']:.0f} us of CPU per 1 kHz poll (simulated sensor and driver "
                  f"on one loop), {out['core_share_median']:.0%} of a core", file=sys.stderr)
        return 1 if out["faults"] else 0
    if args.what == "rsi":
        from ..bench.rsi import run as bench_rsi
        from ..bench.rsi import run_with_monitor
        if args.monitor:
            write_json(args.json, run_with_monitor(args.datagrams or 2500, args.pages, args.rounds,
                                                   args.realtime_priority))
            return 0
        if args.axes is not None:
            from ..bench.rsiaxes import run as bench_axes

            write_json(args.json, bench_axes(args.datagrams or 10_000, args.axes, args.realtime_priority))
            return 0
        out = bench_rsi(args.datagrams or 2500)
        out.pop("rtt_server_ns")
        write_json(args.json, out)
        return 0
    if args.what == "opensees":
        from ..bench.opensees import run as bench_opensees

        write_json(args.json, bench_opensees(repeat=args.repeat))
        return 0
    if args.what == "sweep":
        from ..bench.sweep import bench as bench_sweep

        write_json(args.json, bench_sweep())
        return 0
    if args.what == "substructure":
        from ..bench.substructure import run as bench_substructure

        write_json(args.json, bench_substructure(args.dofs, repeat=args.repeat))
        return 0
    if args.what == "nonlinearity":
        from ..bench.nonlinearity import run as bench_nonlinearity

        out = bench_nonlinearity(args.repeat)
        write_json(args.json, out)
        print(f"{out['score_s_per_record']:.1f} s to score one 8192-sample record ({out['seeds']} networks)",
              file=sys.stderr)
        return 0
    if args.what == "actuators":
        from ..bench.actuators import run as bench_actuators

        write_json(args.json, bench_actuators())
        return 0
    from ..bench.virtual import run as bench_virtual
    write_json(args.json, bench_virtual(args.scenario, check_actuators(args.actuator or "second-order")[0],
                                        args.delay_ms, args.trials, args.repeat))
    return 0
