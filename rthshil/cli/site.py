"""``rthshil site``: the lab as an experimental site that OpenSees or OpenFresco drives."""

from __future__ import annotations

import argparse
import sys

from ..base.cliargs import existing_file, non_negative, output_file, positive
from ..base.config import ConfigError
from ..base.hostport import is_loopback, parse_host_port
from ..base.jsonfile import write_json
from ..transfer.registry import ACTUATORS
from .common import (
    add_cycle_arg,
    add_monitor_args,
    add_motion_model_arg,
    add_scenario_args,
    monitor_launcher,
    period_from_args,
    scenario_from_args,
    with_monitor,
)

DEFAULT_LISTEN = "127.0.0.1:8090"


def add_parser(sub) -> None:
    p = sub.add_parser("site", help="an experimental site for OpenSees' genericClient or OpenFresco's ShadowSite")
    p.add_argument("--protocol", choices=("generic-client", "actor"), default="generic-client",
                   help="generic-client: OpenSees' genericClient element; actor: OpenFresco's ActorSite")
    p.add_argument("--transport", choices=("tcp", "udp"), default="tcp", help="the client's '-udp' option")
    p.add_argument("--listen", default=DEFAULT_LISTEN, help=f"HOST:PORT the client connects to (default {DEFAULT_LISTEN})")
    p.add_argument("--allow-remote", action="store_true",
                   help="let --listen bind an address other than loopback (a control channel to a robot)")
    p.add_argument("--client", default="127.0.0.1", help="the one client address admitted (default 127.0.0.1)")
    p.add_argument("--lab", choices=("emulated", "rsi"), default="emulated",
                   help="emulated: the emulator and simulated sensor in this process; rsi: a real KR C4 and sensor")
    p.add_argument("--mode", choices=("slow", "realtime"), default="slow",
                   help="slow: ramp, hold and read each trial; realtime: the client's steps at a fixed rate")
    p.add_argument("--axes", default="z", help="the robot axes the element's DOFs map to (today: z)")
    add_scenario_args(p)
    p.add_argument("--actuator", choices=ACTUATORS, help="emulated lab: the robot (default: the scenario's, else kr16)")
    add_motion_model_arg(p)
    p.add_argument("--delay-ms", type=non_negative,
                   help="emulated lab: pre- and post-processing delay each side (default: the scenario's, else 10)")
    add_cycle_arg(p)
    p.add_argument("--config", type=existing_file, help="rsi lab: the cell's TOML (deploy/rthshil.toml)")
    p.add_argument("--robot", help="rsi lab: the KR C4's address (default: the config's)")
    p.add_argument("--rsi-listen", help="rsi lab: HOST[:PORT] the RSI server binds (default: the config's)")
    p.add_argument("--ethernet-config", type=existing_file, help="rsi lab: the RSI Ethernet config XML")
    p.add_argument("--can", help="rsi lab: INTERFACE:CHANNEL of the force sensor, e.g. socketcan:can0")
    p.add_argument("--wait-s", type=positive, default=600.0, help="how long to wait for the client (default 600 s)")
    p.add_argument("--record", type=output_file, help="per-cycle CSV record of the server")
    p.add_argument("--json", type=output_file, help="summary file (default: stdout)")
    add_monitor_args(p)
    p.set_defaults(func=run)


def _check_free(host: str, port: int, transport: str) -> None:
    """The client's address can be bound (before a lab starts behind it)."""
    import socket

    kind = socket.SOCK_STREAM if transport == "tcp" else socket.SOCK_DGRAM
    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, kind) as sock:
            if transport == "tcp":
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((host, port))
    except OSError as exc:
        raise ConfigError(f"--listen {host}:{port}: cannot bind it ({exc.strerror or exc})") from None


def run(args: argparse.Namespace) -> int:
    from ..model.overrides import apply_overrides
    from ..site.listener import resolve_client
    from ..site.run import SiteRun

    host, port = parse_host_port(args.listen, 8090, "--listen")
    if not is_loopback(host) and not args.allow_remote:
        raise ConfigError(f"--listen {host} is not a loopback address: a site is a control channel to a robot; "
                          "add --allow-remote to bind it (and --client for the one address admitted)")
    _check_free(host, port, args.transport)
    try:
        client_ip = resolve_client(args.client)
    except ValueError as exc:
        raise ConfigError(f"--client: {exc}") from None
    if not is_loopback(client_ip) and is_loopback(host):
        raise ConfigError(f"--client {args.client} cannot reach --listen {host} (a loopback address): "
                          "listen on the address the client reaches, with --allow-remote")
    axes = tuple(a.strip() for a in args.axes.split(",") if a.strip())
    scenario = scenario_from_args(args)
    if axes != scenario.site.axes:
        scenario = apply_overrides(scenario, {"site.axes": list(axes)})
    if scenario.site.realtime.compensator != "none" and args.mode == "realtime" and args.lab == "rsi" \
            and scenario.site.realtime.lead_s is None:
        raise ConfigError("--mode realtime against a real KR C4 needs the delay to lead by: measure the link with "
                          "rthshil bench latency --target ROBOT and set site.realtime.lead_s (or "
                          "site.realtime.compensator = 'none')")
    plan = SiteRun(args.protocol, args.transport, host, port, client_ip, args.mode, args.wait_s, args.record)
    launcher = monitor_launcher(args)
    monitor = None
    if launcher is not None:
        def monitor(server):
            return launcher.start(server, f"site: {scenario.name} ({args.protocol}, {args.mode})", None)
    summary = with_monitor(launcher, lambda: _run_lab(args, scenario, plan, monitor))
    write_json(args.json, summary)
    site = summary["site"]
    print(f"site: {site['trials']} trials, {site['commits']} commits, ended {summary['ended']}"
          + (f", {summary['late_steps']} late steps" if args.mode == "realtime" else "")
          + (f"; FAULT {summary['fault']}" if summary.get("fault") else ""), file=sys.stderr)
    return 1 if summary.get("fault") else 0


def _run_lab(args: argparse.Namespace, scenario, plan, monitor) -> dict:
    """The site with the lab ``--lab`` names behind it; its summary."""
    import asyncio

    from ..site.run import run_emulated_site, run_rsi_site

    if args.lab == "emulated":
        for option in ("config", "robot", "rsi_listen", "ethernet_config", "can"):
            if getattr(args, option) is not None:
                raise ConfigError(f"--{option.replace('_', '-')} is for --lab rsi")
        from ..lab.loopback import loopback_transfer

        period = period_from_args(args)
        transfer = loopback_transfer(scenario, args.actuator, None if args.delay_ms is None else args.delay_ms * 1e-3,
                                     args.motion_model, period)
        return asyncio.run(run_emulated_site(scenario, transfer, plan, period, monitor=monitor))
    else:
        for option in ("actuator", "delay_ms", "motion_model"):
            if getattr(args, option) is not None:
                raise ConfigError(f"--{option.replace('_', '-')} is for --lab emulated")
        from ..protocol.ethernet import load_ethernet_config
        from ..rsi.settings import load_serve_config

        cfg = load_serve_config(args.config)
        srv = cfg.server
        eth = load_ethernet_config(args.ethernet_config
                                   or (cfg.path(srv.ethernet_config) if srv.ethernet_config else None))
        rsi_host, rsi_port = (parse_host_port(args.rsi_listen, eth.port, "--rsi-listen") if args.rsi_listen
                              else (srv.listen, eth.port))
        return asyncio.run(run_rsi_site(scenario, cfg, eth, args.robot or srv.robot, rsi_host, rsi_port, plan,
                                           args.can, monitor=monitor))
