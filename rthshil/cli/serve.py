"""``rthshil serve``: the RSI server against a KR C4 (or the emulator): hold, sine or rths."""

from __future__ import annotations

import argparse

from ..base.cliargs import count, existing_file, output_file, positive
from ..base.config import ConfigError
from ..base.hostport import parse_host_port
from ..base.jsonfile import write_json
from .common import add_monitor_args, monitor_launcher, with_monitor


def add_parser(sub) -> None:
    p = sub.add_parser("serve", help="the RSI server: answer a KR C4 (or the emulator) every cycle")
    p.add_argument("--task", choices=("hold", "sine", "rths"), default="hold")
    p.add_argument("--config", type=existing_file, help="the cell's TOML (deploy/rthshil.toml); default: shipped settings")
    p.add_argument("--listen", help="HOST[:PORT] to bind (default: 0.0.0.0 and the Ethernet config's port)")
    p.add_argument("--robot", help="the controller's address; replies go to it only (default 127.0.0.1)")
    p.add_argument("--ethernet-config", type=existing_file, help="the RSI Ethernet config XML (default: the shipped one)")
    p.add_argument("--duration", type=positive, help="stop after this many seconds")
    p.add_argument("--record", type=output_file, help="per-cycle CSV record (rths: default in the config's record_dir)")
    p.add_argument("--can", help="INTERFACE:CHANNEL of the force sensor (rths), e.g. socketcan:can0")
    p.add_argument("--scenario", help="scenario of the rths task (default: the config's)")
    p.add_argument("--trials", type=count, help="trials of the rths task")
    p.add_argument("--touch-off", action="store_true", default=None,
                   help="rths: probe for the specimen before the first trial and correct the interface's zero "
                        "(default: the config's [experiment] touch_off)")
    p.add_argument("--axes", help="sine: in joint space on these axes, e.g. A1 or A1,A3 (needs AK in RECEIVE)")
    p.add_argument("--json", type=output_file, help="summary file (default: stdout)")
    add_monitor_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import asyncio

    from ..model.multiscenario import load_any_scenario
    from ..protocol.ethernet import load_ethernet_config
    from ..rsi.serve import ServeRun, check, serve
    from ..rsi.settings import load_serve_config

    for option, value, task in (("--can", args.can, "rths"), ("--scenario", args.scenario, "rths"),
                                ("--trials", args.trials, "rths"), ("--axes", args.axes, "sine"),
                                ("--touch-off", args.touch_off, "rths")):
        if value is not None and args.task != task:
            raise ConfigError(f"{option} is for --task {task}, not --task {args.task}")
    cfg = load_serve_config(args.config)
    srv = cfg.server
    eth = load_ethernet_config(args.ethernet_config or (cfg.path(srv.ethernet_config) if srv.ethernet_config else None))
    host, port = parse_host_port(args.listen, eth.port, "--listen") if args.listen else (srv.listen, eth.port)
    plan = ServeRun(args.task, eth, host, port, args.robot or srv.robot,
                    load_any_scenario(args.scenario or cfg.experiment.scenario) if args.task == "rths" else None,
                    args.trials, args.duration, args.record, args.can,
                    tuple(a.strip() for a in args.axes.split(",") if a.strip()) if args.axes else (), args.touch_off)
    check(cfg, plan)  # before the sensor is opened
    launcher = monitor_launcher(args)  # its address checked before the sensor opens
    summary = with_monitor(launcher, lambda: asyncio.run(serve(cfg, plan, launcher.start if launcher else None)))
    write_json(args.json, summary)
    return 1 if summary.get("fault") else 0
