"""``rthshil bench``: benchmarks that print JSON (virtual, actuators, rsi, latency, nonlinearity, soak,
substructure)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from ..config import ConfigError
from ..hostport import parse_host_port
from .common import add_cycle_arg, add_motion_model_arg, check_actuators, is_arm, options_for, positive, write_json


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks that print JSON")
    p.add_argument("what", choices=("virtual", "actuators", "rsi", "latency", "nonlinearity", "soak", "substructure",
                                          "sweep", "opensees"))
    p.add_argument("--dofs", default="10,500,1000", help="substructure: the shear buildings' sizes")
    p.add_argument("--minutes", type=float, default=10.0, help="soak: how long the emulated experiment runs")
    p.add_argument("--datagrams", type=int, default=2500, help="rsi: datagrams sent at 4 ms")
    p.add_argument("--monitor", action="store_true",
                   help="rsi: without and with the browser monitor attached and --pages pages open")
    p.add_argument("--pages", type=int, default=2, help="rsi --monitor: pages watching (headless Chromium)")
    p.add_argument("--rounds", type=int, default=3, help="rsi --monitor: runs without and with, alternating")
    p.add_argument("--realtime-priority", type=int, metavar="N",
                   help="rsi --monitor: run the server at SCHED_FIFO N, as deploy/rthshil.toml does (80)")
    p.add_argument("--target", help="latency: the KR C4's address and the port to listen on, ROBOT[:PORT]")
    p.add_argument("--emulate", action="store_true", help="latency: run against the emulator")
    add_motion_model_arg(p)
    add_cycle_arg(p)
    p.add_argument("--pre-delay-ms", type=float, default=16.0)
    p.add_argument("--post-delay-ms", type=float, default=16.0)
    p.add_argument("--duration", type=float, default=90.0, help="latency: seconds of sine")
    p.add_argument("--expect-ms", type=float, default=32.0)
    p.add_argument("--tolerance-ms", type=float, default=2.0)
    p.add_argument("--plots", help="latency: folder for the commanded-vs-measured figure")
    p.add_argument("--scenario", default="kist-table1")
    p.add_argument("--actuator", help="virtual: default second-order; latency: default ideal")
    p.add_argument("--delay-ms", type=float, default=10.0)
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--repeat", type=int, default=3, help="virtual, nonlinearity: runs; the best (and median) is reported")
    p.add_argument("--json", help="result file (default: stdout)")
    p.set_defaults(func=run)


def bench_actuators(steps: int = 4000) -> list[dict[str, Any]]:
    """Cost (us) of one 1 kHz actuator step, per actuator and motion model, on a 0.25 Hz heave."""
    import math

    from ..actuators import REGISTRY, make_actuator

    cases = [(name, {"motion_model": m} if m else {}) for name, kind in REGISTRY.items()
             for m in (kind.motion_models or (None,))]
    out = []
    for name, opts in cases:
        act = make_actuator(name, 0.001, **opts)
        act.reset(0.1)
        refs = [0.1 - 0.005 * (1.0 - math.cos(2.0 * math.pi * 0.25 * k * 0.001)) for k in range(1, steps + 1)]
        t0 = time.perf_counter()
        for r in refs:
            act.step(0.001, r)
        out.append({"actuator": name, **opts, "us_per_step": (time.perf_counter() - t0) / steps * 1e6})
    return out


def bench_latency(args: argparse.Namespace) -> int:
    import asyncio

    from ..latency import report, run_latency

    if bool(args.target) == bool(args.emulate):
        raise ConfigError("bench latency takes either --target ROBOT[:PORT] (a real KR C4) or --emulate")
    positive("--duration", args.duration)
    actuator = check_actuators(args.actuator or "ideal")[0]
    robot, port = parse_host_port(args.target, 49152, "--target") if args.target else ("127.0.0.1", 0)
    opts = options_for(actuator, args) if is_arm(actuator) else {}
    run_ = asyncio.run(run_latency(args.duration, args.emulate, robot, port, actuator, args.pre_delay_ms,
                                   args.post_delay_ms, actuator_options=opts, cycle_ms=args.cycle_ms))
    out = report(run_, args.expect_ms, args.tolerance_ms)
    out["actuator"] = actuator if args.emulate else "real robot"
    if args.plots:
        from ..plots import latency_trace

        out["plots"] = [str(latency_trace(run_["result"], Path(args.plots) / "latency_command_vs_measured.png"))]
    write_json(args.json, out)
    axes = ", ".join(f"{k} {v['delay_ms']:.2f} ms" for k, v in out["axes"].items())
    print(f"total delay {out['estimated_delay_ms']:.2f} ms ({axes}); {out['packets']} packets, lost {out['lost']}, "
          f"late {out['late']}; expected {args.expect_ms:g} +- {args.tolerance_ms:g} ms: {out['verdict']}",
          file=sys.stderr)
    return 0 if out["verdict"] == "PASS" else 1


# the targets for a 20-trial campaign, start-up included: the cheap 1-D actuators 100x, the KR16
# 40x (issue 17); the Stewart platform and the IRB 120 keep the first plan's 20x
VIRTUAL_TARGETS = {"kr16": 40.0, "irb120": 20.0, "stewart": 20.0}


def bench_virtual(args: argparse.Namespace) -> int:
    actuator = check_actuators(args.actuator or "second-order")[0]
    cmd = [sys.executable, "-m", "rthshil", "virtual", "--scenario", args.scenario, "--actuator", actuator,
           "--delay-ms", str(args.delay_ms), "--trials", str(args.trials), "--quiet", "--json", "-"]
    runs = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            return proc.returncode
        result = json.loads(proc.stdout)
        runs.append({"process_wall_s": wall, "in_process_wall_s": result["wall_s"],
                     "trials_wall_s": result["trials_wall_s"], "simulated_s": result["simulated_s"]})
    best = min(runs, key=lambda r: r["process_wall_s"])
    steps = round(best["simulated_s"] / 1e-3)
    target = VIRTUAL_TARGETS.get(actuator, 100.0)
    factor = best["simulated_s"] / best["process_wall_s"]
    write_json(args.json, {
        "benchmark": "virtual campaign, one process, start-up included",
        "command": " ".join(cmd[1:]),
        "trials": args.trials,
        "simulated_s": best["simulated_s"],
        "process_wall_s": best["process_wall_s"],
        "realtime_factor": factor,
        "realtime_factor_excluding_startup": best["simulated_s"] / best["in_process_wall_s"],
        "realtime_factor_trials_only": best["simulated_s"] / best["trials_wall_s"],
        # where the time goes: the interpreter and imports before the command runs; the command's
        # set-up (scenario, reference cache, models, scipy.signal for the ILC's Q filter); the trials
        "startup_s": best["process_wall_s"] - best["in_process_wall_s"],
        "setup_s": best["in_process_wall_s"] - best["trials_wall_s"],
        "trials_s": best["trials_wall_s"],
        "us_per_step": best["trials_wall_s"] / steps * 1e6 if steps else None,
        "runs": runs,
        "target_realtime_factor": target,
        "target_met": factor >= target,
    })
    return 0


def bench_soak(args: argparse.Namespace) -> int:
    """The loopback for ``--minutes``: trials done, faults, RSS slope, late packets and p99 per minute."""
    import asyncio
    import math

    from ..loopback import LoopbackFault, run_loopback
    from ..scenario import load_scenario
    from ..soak import SoakMonitor

    positive("--minutes", args.minutes)
    actuator = check_actuators(args.actuator or "kr16")[0]
    scenario = load_scenario(args.scenario)
    settle_s, return_s = 0.5, 1.0
    trials = max(1, math.ceil(args.minutes * 60.0 / (settle_s + scenario.trial_duration_s + return_s)))
    monitors: list[SoakMonitor] = []

    def monitor(server, emu):
        monitors.append(SoakMonitor(server, emu))
        return monitors[-1]

    print(f"rthshil bench soak: {trials} trials of {scenario.name} on the {actuator}, about {args.minutes:g} min",
          file=sys.stderr)
    try:
        result = asyncio.run(run_loopback(scenario, actuator, args.delay_ms, trials, options_for(actuator, args)
                                          if is_arm(actuator) else {}, settle_s=settle_s, return_s=return_s,
                                          cycle_ms=args.cycle_ms, monitor=monitor))
    except LoopbackFault as exc:
        print(f"rthshil bench soak: {exc}", file=sys.stderr)
        return 1
    d = result.as_dict()
    mon = monitors[0]
    warmup_s = 60.0 if args.minutes > 2 else 10.0
    slope = mon.rss_slope_kb_per_s(warmup_s)
    done = [t for t in d["trials"] if t["learned"]]
    ok = len(done) == trials and d["fault"] is None and not (slope > 10.0)
    out = {
        "benchmark": "soak: the fully emulated loopback for minutes, memory and link per minute",
        "minutes": args.minutes, "trials_planned": trials, "trials_done": len(done),
        "trials_repeated": sum(t["repeated"] for t in d["trials"]), "fault": d["fault"],
        "rss_start_mb": mon.samples[0][1] / 2**20 if mon.samples else None,
        "rss_end_mb": mon.samples[-1][1] / 2**20 if mon.samples else None,
        "rss_slope_after_warmup_kb_per_s": slope, "warmup_s": warmup_s, "target_rss_slope_kb_per_s": 10.0,
        "per_minute": mon.minutes, "late_packets": d["late_packets"], "rsi_timeouts": d["rsi_timeouts"],
        "latency": d["latency"], "force_age_us": d["server"]["task"]["force_age_us"],
        "e_rms_rel_first_last": [d["trials"][0]["e_rms_rel"], d["trials"][-1]["e_rms_rel"]],
        "verdict": "PASS" if ok else "FAIL",
    }
    write_json(args.json, out)
    print(f"soak: {len(done)}/{trials} trials, fault {d['fault']}, RSS slope {slope:.2f} kB/s after warm-up, "
          f"late {d['late_packets']}: {out['verdict']}", file=sys.stderr)
    return 0 if ok else 1


def run(args: argparse.Namespace) -> int:
    if args.what == "soak":
        return bench_soak(args)
    if args.repeat < 1:
        raise ConfigError(f"--repeat must be at least 1, got {args.repeat}")
    if args.what == "latency":
        return bench_latency(args)
    if args.what == "rsi":
        from ..rsi.bench import run as bench_rsi

        positive("--datagrams", args.datagrams)
        if args.monitor:
            from ..rsi.bench import run_with_monitor

            positive("--pages", args.pages)
            if args.realtime_priority is not None and not 1 <= args.realtime_priority <= 99:
                raise ConfigError(f"--realtime-priority must be 1..99, got {args.realtime_priority}")
            positive("--rounds", args.rounds)
            write_json(args.json, run_with_monitor(args.datagrams, args.pages, args.rounds, args.realtime_priority))
            return 0
        out = bench_rsi(args.datagrams)
        out.pop("rtt_server_ns")
        write_json(args.json, out)
        return 0
    if args.what == "opensees":
        from ..bench_opensees import run as bench_opensees

        write_json(args.json, bench_opensees(repeat=args.repeat))
        return 0
    if args.what == "sweep":
        from ..sweep import bench as bench_sweep

        write_json(args.json, bench_sweep())
        return 0
    if args.what == "substructure":
        from ..bench_substructure import run as bench_substructure

        try:
            dofs = tuple(int(d) for d in args.dofs.split(","))
        except ValueError:
            raise ConfigError(f"--dofs takes sizes like 10,500,1000, got {args.dofs!r}") from None
        for d in dofs:
            positive("--dofs", d)
        write_json(args.json, bench_substructure(dofs, repeat=args.repeat))
        return 0
    if args.what == "nonlinearity":
        from ..analysis.bench import run as bench_nonlinearity

        out = bench_nonlinearity(args.repeat)
        write_json(args.json, out)
        print(f"{out['score_s_per_record']:.1f} s to score one 8192-sample record ({out['seeds']} networks)",
              file=sys.stderr)
        return 0
    if args.what == "actuators":
        write_json(args.json, {"benchmark": "one 1 kHz actuator step (us), 4000 steps of a 0.25 Hz heave",
                               "results": bench_actuators()})
        return 0
    return bench_virtual(args)
