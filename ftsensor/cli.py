"""``ftsensor probe``: identify a CAN force/torque sensor and measure its polling."""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import Sequence

import can
import numpy as np

from .driver import FTSensor
from .simulated import SimulatedSensor


async def probe(interface: str, channel: str, *, simulate: bool, rate: float, seconds: float,
                base_id: int, bitrate: int, tare: int) -> dict:
    bus_kwargs = {"interface": interface, "channel": channel}
    if interface not in ("virtual", "socketcan"):
        bus_kwargs["bitrate"] = bitrate
    bus = can.Bus(**bus_kwargs)
    sim_bus = sim = None
    try:
        if simulate:
            sim_bus = can.Bus(interface=interface, channel=channel)
            sim = SimulatedSensor(sim_bus, base_id, wrench=lambda: (1.5, -2.0, 30.0, 0.2, -0.1, 0.05),
                                  bitrate=bitrate)
            sim.start()
        sensor = FTSensor(bus, base_id, rate_hz=rate)
        ident = await sensor.start(poll=False)
        print(f"sensor {ident.serial}, firmware {'.'.join(map(str, ident.firmware))}, "
              f"CPF {ident.counts_per_force}, CPT {ident.counts_per_torque}", file=sys.stderr)
        for row in ident.matrix:
            print("  " + " ".join(f"{v:12.4f}" for v in row), file=sys.stderr)
        bias = await sensor.tare(tare) if tare else None
        t0 = time.monotonic()
        sensor.start_polling()
        await asyncio.sleep(seconds)
        elapsed = time.monotonic() - t0  # before stop(): it joins the notifier's thread
        await sensor.stop()
        samples = [s for s in sensor.samples() if s.t >= t0]
        valid = [s for s in samples if s.valid]
        mean = np.mean([s.wrench for s in valid], axis=0).tolist() if valid else [math.nan] * 6
        c = sensor.counters
        return {
            "interface": interface, "channel": channel, "base_id": base_id, "simulated": simulate,
            "identity": ident.as_dict(),
            "tare_bias_counts": bias.tolist() if bias is not None else None,
            "seconds": elapsed,
            "rate_target_hz": rate,
            "rate_hz": len(samples) / elapsed,
            "samples": len(samples),
            "invalid_samples": len(samples) - len(valid),
            "lost": c["timeouts"],
            "counters": dict(c),
            "latency": sensor.latency_percentiles(),
            "mean_wrench": dict(zip(("Fx_n", "Fy_n", "Fz_n", "Tx_nm", "Ty_nm", "Tz_nm"), mean)),
        }
    finally:
        if sim is not None:
            sim.stop()
        for b in (bus, sim_bus):
            if b is not None:
                b.shutdown()


class _Parser(argparse.ArgumentParser):
    """One line for every mistake, exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _number(kind: type, minimum: float, above: bool = False):
    """An argparse type: a finite ``kind`` at least (or, ``above``, more than) ``minimum``."""

    def parse(text: str):
        try:
            value = int(text, 0) if kind is int else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not math.isfinite(value) or value < minimum or (above and value == minimum):
            raise argparse.ArgumentTypeError(f"must be {'above' if above else 'at least'} {minimum:g}, got {text}")
        return value

    return parse


def _output(text: str) -> str:
    if Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, not a file")
    return text


def main(argv: Sequence[str] | None = None) -> int:
    parser = _Parser(prog="ftsensor", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    pr = sub.add_parser("probe", help="read identity and calibration, then poll and report rate and latency")
    pr.add_argument("--interface", default="virtual", help="python-can interface: virtual, socketcan, ...")
    pr.add_argument("--channel", default="ftsensor", help="bus channel, e.g. can0, vcan0 or a virtual name")
    pr.add_argument("--simulate", action="store_true", help="start a simulated sensor on the same channel")
    pr.add_argument("--rate", type=_number(float, 0.0, above=True), default=1000.0, help="polling rate (Hz)")
    pr.add_argument("--seconds", type=_number(float, 0.0, above=True), default=2.0)
    pr.add_argument("--base-id", type=_number(int, 0), default=0x20, help="the sensor's base ID (0x20 by default)")
    pr.add_argument("--bitrate", type=_number(int, 1), default=1_000_000)
    pr.add_argument("--tare", type=_number(int, 0), default=0, metavar="N", help="tare from N readings before measuring")
    pr.add_argument("--json", type=_output, help="result file (default: stdout)")
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a mistake (one line printed, code 2) or --help
        return int(exc.code or 0)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s", force=True)
    try:
        result = asyncio.run(probe(args.interface, args.channel, simulate=args.simulate, rate=args.rate,
                                   seconds=args.seconds, base_id=args.base_id, bitrate=args.bitrate,
                                   tare=args.tare))
    except (can.CanError, OSError, TimeoutError, ValueError, ImportError, NotImplementedError) as exc:
        # no such bus or interface, no sensor answering
        print(f"ftsensor: {exc or type(exc).__name__}", file=sys.stderr)
        return 2
    text = json.dumps(result, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n")
    else:
        print(text)
    lat = result["latency"]
    print(f"rate {result['rate_hz']:.0f} Hz, latency p50 {lat.get('p50_us', math.nan):.0f} us, "
          f"p99 {lat.get('p99_us', math.nan):.0f} us, invalid {result['invalid_samples']}, lost {result['lost']}",
          file=sys.stderr)
    return 0
