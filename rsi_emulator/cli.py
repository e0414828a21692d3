"""``rsi-emulator``: the KR C4, its robot and the specimen, talking RSI to a server."""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
from typing import Sequence

from rthshil.base.cliargs import Parser, count, existing_file, non_negative, number, output_file, positive, probability
from rthshil.base.config import ConfigError
from rthshil.base.hostport import parse_host_port
from rthshil.base.jsonfile import write_json
from rthshil.model.multiscenario import load_any_scenario
from rthshil.model.settings import MOTION_MODELS
from rthshil.protocol.cycle import CYCLES_MS, DEFAULT_CYCLE_MS, rsi_period
from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.transfer.registry import ACTUATORS, actuator_kind, actuator_options

from .emulator import Emulator, EmulatorSettings


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="rsi-emulator", description=__doc__)
    p.add_argument("--server", default="127.0.0.1:49152", help="HOST:PORT of the RSI server")
    p.add_argument("--actuator", choices=ACTUATORS,
                   help="the robot (default: ideal; kr16 with an Ethernet config of axis corrections)")
    p.add_argument("--motion-model", default="independent", choices=MOTION_MODELS)
    p.add_argument("--pre-delay-ms", type=non_negative, default=16.0, help="reply to motion, the protocol's cycle included")
    p.add_argument("--post-delay-ms", type=non_negative, default=16.0, help="motion to RIst")
    p.add_argument("--jitter-ms", type=non_negative, default=0.0, help="each datagram leaves up to this much late")
    p.add_argument("--loss", type=probability, default=0.0, help="probability a datagram is lost (each direction)")
    p.add_argument("--duplicate", type=probability, default=0.0, help="probability a datagram is sent twice")
    p.add_argument("--reorder", type=probability, default=0.0, help="probability a datagram is sent after the next")
    p.add_argument("--cycle-ms", type=float, default=DEFAULT_CYCLE_MS, choices=tuple(CYCLES_MS.values()),
                   help="4 (#IPO_FAST) or 12 (#IPO)")
    p.add_argument("--ipoc-step", type=count, help="IPOC advance per datagram (default: the cycle in ms, as a KR C4)")
    p.add_argument("--timeout", type=count, default=100, help="late packets before RSITimeout")
    p.add_argument("--timeout-mode", default="consecutive", choices=("consecutive", "cumulative"))
    p.add_argument("--correction", default="absolute", choices=("absolute", "relative"),
                   help="RSI_ON mode (the shipped KRL program uses #ABSOLUTE)")
    p.add_argument("--duration", type=positive, help="seconds; without it, until RSI stops or Ctrl-C")
    p.add_argument("--ethernet-config", type=existing_file, help="the Ethernet config XML (default: the shipped one)")
    p.add_argument("--scenario", default="kist-table1",
                   help="the specimen's scenario (a multi-axis one hangs its specimen from the flange's whole pose)")
    p.add_argument("--can", help="INTERFACE:CHANNEL for the simulated force sensor, e.g. virtual:rths, socketcan:vcan0")
    p.add_argument("--sensor-base-id", type=number(int, 0, 0x7F), default=0x20)
    p.add_argument("--signal", action="append", metavar="TAG=VALUE",
                   help="a SEND value the models do not make, e.g. OvPro.R=50 (defaults: OvPro.R=100, ProgStatus.R=3)")
    p.add_argument("--stall-ms", type=non_negative, default=0.0, help="stall the controller this long every --stall-every-s")
    p.add_argument("--stall-every-s", type=positive, default=1.0)
    p.add_argument("--precise", action="store_true",
                   help="spin the last 1.5 ms before each deadline: sub-0.1 ms period jitter for some CPU")
    p.add_argument("--json", type=output_file, help="summary file (default: stdout)")
    return p


async def _run(args: argparse.Namespace) -> dict:
    cfg = load_ethernet_config(args.ethernet_config)
    axis = cfg.correction_space() == "axis"
    actuator = args.actuator or ("kr16" if axis else "ideal")  # axis corrections move an arm's joints
    if axis and not actuator_kind(actuator).arm:
        raise ConfigError(f"{cfg.path} corrects axes (AK): --actuator {actuator} has no joints; use an arm "
                          "(--actuator kr16 or irb120)")
    opts = actuator_options(actuator, args.motion_model)
    signals = dict(EmulatorSettings().signals)
    for item in args.signal or []:
        tag, sep, value = item.partition("=")
        try:
            signals[tag.strip()] = float(value)
        except ValueError:
            raise ConfigError(f"--signal takes TAG=NUMBER, got '{item}'") from None
        if not sep:
            raise ConfigError(f"--signal takes TAG=NUMBER, got '{item}'")
    settings = EmulatorSettings(
        signals=signals, server=parse_host_port(args.server, None, "--server"), actuator=actuator, actuator_options=opts,
        pre_delay_s=args.pre_delay_ms * 1e-3, post_delay_s=args.post_delay_ms * 1e-3, jitter_s=args.jitter_ms * 1e-3,
        loss=args.loss, duplicate=args.duplicate, reorder=args.reorder, period=rsi_period(args.cycle_ms, "--cycle-ms"),
        ipoc_step=args.ipoc_step, timeout=args.timeout, timeout_mode=args.timeout_mode,
        correction=args.correction, duration_s=args.duration, precise_timing=args.precise,
        stall_s=args.stall_ms * 1e-3, stall_every_s=args.stall_every_s)
    emu = Emulator(cfg, settings, load_any_scenario(args.scenario))
    sensor = bus = None
    if args.can:
        import can

        from ftsensor import SimulatedSensor
        from ftsensor.selectable import SelectableVirtualBus

        iface, _, channel = args.can.partition(":")
        try:
            # python-can's virtual bus as the selectable one (the same channels), so that the
            # sensor answers from this loop as it does on SocketCAN
            bus = SelectableVirtualBus(channel) if iface == "virtual" else can.Bus(interface=iface, channel=channel)
        except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
            raise ConfigError(f"--can {args.can}: no such CAN bus here ({exc or type(exc).__name__}); "
                              "python-can's virtual bus is --can virtual:NAME") from None
        sensor = SimulatedSensor(bus, args.sensor_base_id, wrench=emu.wrench)
    loop = asyncio.get_running_loop()
    if sensor is not None:
        # on the emulator's loop where the bus has a file descriptor: no thread then waits for the
        # interpreter while the emulator's cycles run (replies were up to ms late in one process)
        served = sensor.serve(loop)
        print(f"rsi-emulator: simulated sensor {args.sensor_base_id:#x} on {args.can}, served from its {served}",
              file=sys.stderr)
    task = asyncio.current_task()
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            loop.add_signal_handler(sig, task.cancel)  # type: ignore[union-attr]
        except (NotImplementedError, RuntimeError):
            pass
    print(f"rsi-emulator: {actuator}, pre {args.pre_delay_ms:g} ms + post {args.post_delay_ms:g} ms, "
          f"{args.correction} corrections, cycle {args.cycle_ms:g} ms -> {args.server}", file=sys.stderr)
    try:
        return await emu.run()
    except asyncio.CancelledError:
        emu.stop_reason = "interrupted (RSI_OFF)"
        return emu.summary()
    finally:
        if sensor is not None:
            sensor.stop()
        if bus is not None:
            bus.shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # a mistake (one line printed, code 2) or --help
        return int(exc.code or 0)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s", force=True)
    try:
        summary = asyncio.run(_run(args))
    except (ConfigError, ValueError) as exc:
        print(f"rsi-emulator: {exc}", file=sys.stderr)
        return 2
    try:
        write_json(args.json, summary)
    except ConfigError as exc:
        print(f"rsi-emulator: {exc}", file=sys.stderr)
        return 2
    c = summary["counters"]
    print(f"rsi-emulator: {summary['cycles']} cycles, {c['matched']} replies matched, {c['late']} late, "
          f"Delay {summary['delay_reported']}; stop: {summary['stop']}", file=sys.stderr)
    return int(summary["exit_code"])
