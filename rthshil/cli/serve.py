"""``rthshil serve``: the RSI server against a KR C4 (or the emulator): hold, sine or rths."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

from ..hostport import parse_host_port
from .common import add_monitor_args, monitor_launcher, write_json


def add_parser(sub) -> None:
    p = sub.add_parser("serve", help="the RSI server: answer a KR C4 (or the emulator) every cycle")
    p.add_argument("--task", choices=("hold", "sine", "rths"), default="hold")
    p.add_argument("--config", help="the cell's TOML (deploy/rthshil.toml); default: shipped settings")
    p.add_argument("--listen", help="HOST[:PORT] to bind (default: 0.0.0.0 and the Ethernet config's port)")
    p.add_argument("--robot", help="the controller's address; replies go to it only (default 127.0.0.1)")
    p.add_argument("--ethernet-config", help="the RSI Ethernet config XML (default: the shipped one)")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--record", help="per-cycle CSV record (rths: default in the config's record_dir)")
    p.add_argument("--can", help="INTERFACE:CHANNEL of the force sensor (rths), e.g. socketcan:can0")
    p.add_argument("--scenario", help="scenario of the rths task (default: the config's)")
    p.add_argument("--trials", type=int, help="trials of the rths task")
    p.add_argument("--axes", help="sine: in joint space on these axes, e.g. A1 or A1,A3 (needs AK in RECEIVE)")
    p.add_argument("--json", help="summary file (default: stdout)")
    add_monitor_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import asyncio

    from ..forcesource import open_force_source
    from ..rsi import realtime
    from ..rsi.ethernet import load_ethernet_config
    from ..rsi.recorder import Recorder
    from ..rsi.runner import ServerRunner
    from ..rsi.server import RsiServer, require_channels
    from ..rsi.settings import load_serve_config
    from ..rsi.tasks import HoldTask, RthsTask, SineTask
    from ..scenario import load_scenario

    cfg = load_serve_config(args.config)
    srv = cfg.server
    cycle_s = srv.cycle_ms * 1e-3
    eth_path = args.ethernet_config or (cfg.path(srv.ethernet_config) if srv.ethernet_config else None)
    eth = load_ethernet_config(eth_path)
    host, port = parse_host_port(args.listen, eth.port, "--listen") if args.listen else (srv.listen, eth.port)
    robot = args.robot or srv.robot
    scenario = load_scenario(args.scenario or cfg.experiment.scenario) if args.task == "rths" else None
    space = eth.correction_space()
    if args.task == "rths":  # before the sensor is opened
        require_channels(eth, "rths", RthsTask.AXIS_NEEDS if space == "axis" else RthsTask.needs)
    launcher = monitor_launcher(args)  # its address checked before the sensor opens
    report = realtime.apply(cfg.realtime.priority, cfg.realtime.cpus, cfg.realtime.lock_memory)

    async def serve() -> dict:
        sensor = None
        if args.task == "hold":
            task = HoldTask(args.duration)
        elif args.task == "sine":
            sine = cfg.sine
            if args.axes:
                sine = replace(sine, axes=tuple(a.strip() for a in args.axes.split(",") if a.strip()))
            task = SineTask(sine)
        else:
            sensor = open_force_source(cfg.sensor.vendor, cfg.sensor.spec(args.can))
        try:
            if sensor is not None:
                await sensor.start()
                if cfg.sensor.tare_samples:
                    await sensor.tare(cfg.sensor.tare_samples)
                task = RthsTask(scenario, sensor, args.trials or cfg.experiment.trials, cfg.experiment.settle_s,
                                cfg.experiment.return_s, cfg.sensor.force, cycle_s=cycle_s, space=space,
                                arm=cfg.experiment.arm)
            record = args.record or (str(cfg.path(srv.record_dir) / f"serve-{args.task}-{time.strftime('%Y%m%d-%H%M%S')}.csv")
                                     if args.task == "rths" else None)
            server = RsiServer(eth, task, robot, cfg.limits, cycle_s, srv.watchdog_ms * 1e-3, srv.message)
            listeners = [Recorder(record)] if record else []
            if launcher is not None:
                from ..monitor.launch import reference_at_command_period

                ref = reference_at_command_period(task.scenario) if args.task == "rths" else None
                listeners.append(launcher.start(server, scenario.name if scenario else args.task, ref))
            runner = ServerRunner(server, host, port, listeners, device=srv.interface, handle_signals=True)
            bound = await runner.start()
            print(f"rthshil serve: task {args.task} on {host}:{bound}, robot {robot}, cycle {srv.cycle_ms:g} ms, "
                  f"SENTYPE {eth.sentype}, Ethernet config {eth.path}", file=sys.stderr, flush=True)
            summary = await runner.run(args.duration)
            summary["interrupted"] = summary["ended"] == "interrupted"
            summary["record"] = record
        finally:
            if sensor is not None:
                await sensor.stop()
            if launcher is not None:
                launcher.close()
        if launcher is not None:
            summary["monitor"] = launcher.summary()
        if sensor is not None:
            summary["sensor"] = sensor.summary()
        summary["realtime"] = report
        return summary

    summary = asyncio.run(serve())
    write_json(args.json, summary)
    return 1 if summary.get("fault") else 0
