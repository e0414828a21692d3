"""The ``rthshil`` command line: reference, virtual, accuracy, scenario, bench."""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Sequence

from .config import ConfigError, from_mapping, to_mapping
from .scenario import BUILTIN, Scenario, load_scenario

log = logging.getLogger("rthshil")


def _write_json(path: str | None, data: Any) -> None:
    text = json.dumps(data, indent=2)
    if path in (None, "-"):
        print(text)
    else:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    """Set dotted keys (``ilc.lp``) and rebuild, so every value is checked as in a file."""
    data = to_mapping(scenario)
    for key, value in overrides.items():
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"'{key}': '{part}' is not a table")
        node[parts[-1]] = value
    return from_mapping(Scenario, data)


def _scenario_from_args(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.scenario)
    overrides: dict[str, Any] = {}
    for item in getattr(args, "set", None) or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--set takes KEY=VALUE, got '{item}'")
        overrides[key.strip()] = _parse_value(value.strip())
    if getattr(args, "lp", None) is not None:
        overrides["ilc.lp"] = args.lp
    if getattr(args, "fq_cut", None) is not None:
        overrides["ilc.q"] = "lowpass"
        overrides["ilc.q_cut_hz"] = args.fq_cut
    if getattr(args, "q_scalar", None) is not None:
        overrides["ilc.q"] = "scalar"
        overrides["ilc.q_scalar"] = args.q_scalar
    if getattr(args, "kp", None) is not None:
        overrides["kp"] = args.kp
    if getattr(args, "no_npc", False):
        overrides["npc.enabled"] = False
    if getattr(args, "no_ilc", False):
        overrides["ilc.enabled"] = False
    if getattr(args, "integrator", None):
        overrides["solver.integrator"] = args.integrator
    return apply_overrides(scenario, overrides) if overrides else scenario


# -- commands --------------------------------------------------------------------------
def cmd_reference(args: argparse.Namespace) -> int:
    from .reference import reference_solution

    scenario = _scenario_from_args(args)
    ref = reference_solution(scenario, method=args.method, rtol=args.rtol)
    if args.csv:
        Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
        ref.to_csv(args.csv)
    summary = {"scenario": scenario.name, "method": args.method, "rtol": args.rtol, **ref.summary()}
    _write_json(args.json, summary)
    return 0


def _sweep_entries(text: str) -> list[tuple[float, float | None]]:
    out = []
    for item in text.split(","):
        delay, _, cut = item.strip().partition(":")
        out.append((float(delay), float(cut) if cut else None))
    return out


def cmd_virtual(args: argparse.Namespace) -> int:
    from .transfer import ACTUATORS
    from .virtual import TransferSettings, print_progress, run_campaign

    t_start = time.perf_counter()
    scenario = _scenario_from_args(args)
    actuators = [a.strip() for a in args.actuator.split(",") if a.strip()]
    for name in actuators:
        if name not in ACTUATORS:
            raise ConfigError(f"unknown actuator '{name}' (choose from {', '.join(ACTUATORS)})")
    runs: list[tuple[str, Any]] = []
    entries = _sweep_entries(args.sweep_delays) if args.sweep_delays else [(args.delay_ms, None)]
    progress = None if args.quiet else print_progress
    for actuator in actuators:
        options: dict[str, Any] = {}
        if actuator == "second-order":
            options = {"natural_frequency_hz": args.wn_hz, "damping_ratio": args.zeta}
        elif actuator in ("kr16", "irb120"):
            options = {"motion_model": args.motion_model}
        for delay_ms, cut in entries:
            sc = scenario
            label = f"tau = {delay_ms:g} ms"
            if cut is not None:
                sc = apply_overrides(scenario, {"ilc.q": "lowpass", "ilc.q_cut_hz": cut})
                label += f", fQ,cut = {cut:g} Hz"
            elif sc.ilc.q == "lowpass":
                label += f", fQ,cut = {sc.ilc.q_cut_hz:g} Hz"
            if len(actuators) > 1:
                label = f"{actuator}, {label}"
            transfer = TransferSettings(delay_ms * 1e-3, delay_ms * 1e-3, actuator, options)
            if progress and len(entries) * len(actuators) > 1:
                print(f"-- {label}", file=sys.stderr)
            result = run_campaign(sc, transfer, args.trials, progress=progress)
            if result.fault:
                print(f"rthshil: {label}: {result.fault}", file=sys.stderr)
            runs.append((label, result))
    wall = time.perf_counter() - t_start
    if args.record:
        write_record(runs[-1][1].last, args.record)
    results = [r.as_dict() | {"label": label} for label, r in runs]
    simulated = sum(r["simulated_s"] for r in results)
    if len(results) == 1:
        out = results[0]
    else:
        out = {"scenario": scenario.name, "sweep": results}
    if args.motion_model and any(a in ("kr16", "irb120") for a in actuators):
        out["motion_model"] = args.motion_model
    out["simulated_s"] = simulated
    out["wall_s"] = wall
    out["realtime_factor"] = simulated / wall if wall > 0 else None
    if args.plots:
        from . import plots

        d = Path(args.plots)
        d.mkdir(parents=True, exist_ok=True)
        label0, first = runs[0]
        fig = "fig6" if len(actuators) > 1 else "fig5"  # the paper's figure these reproduce
        out["plots"] = [
            str(plots.fig4(first, first.reference, d / "fig4_interface.png")),
            str(plots.fig5b(runs, d / f"{fig}b_convergence.png")),
            str(plots.tracking_error(runs, d / f"{fig}a_tracking_error.png")),
        ]
    _write_json(args.json, out)
    if not args.json or args.json == "-":
        return 0
    last = results[-1]["trials"][-1]
    print(
        f"{scenario.name}: {sum(len(r['trials']) for r in results)} trials, "
        f"final e_rms_rel {last['e_rms_rel']:.3e}; {simulated:.0f} s simulated in {wall:.2f} s "
        f"({simulated / wall:.0f}x real time) -> {args.json}",
        file=sys.stderr,
    )
    return 0


def write_record(rec, path: str) -> None:
    """A virtual trial in the server's per-cycle CSV format (rthshil.rsi.recorder)."""
    import math

    from .rsi.recorder import Recorder

    r = Recorder(path)
    every = max(1, round(rec.t_cycle[1] / (rec.t_step[1] - rec.t_step[0]))) if len(rec.t_cycle) > 1 else 1
    for k in range(rec.cycles_done):
        i = min(k * every, rec.steps_done - 1)
        r.record(k, float(rec.t_cycle[k]), float(rec.z_cycle[k]), float(rec.z_command[k]), float(rec.z_meas[k]),
                 float(rec.force_meas[i]), float(rec.force_damping[i]), math.nan, 0)
    r.close()


def cmd_nonlinearity(args: argparse.Namespace) -> int:
    from .analysis.nonlinearity import Settings, histograms, score

    seeds = tuple(range(args.seeds))
    if args.demo:
        from .analysis.demo import lanl_frame

        out = lanl_frame(Settings(lags=args.lags, stride=args.stride, seeds=seeds, l2=args.l2), Path(args.plots) if args.plots else None,
                         progress=lambda line: print(line, file=sys.stderr, flush=True))
        _write_json(args.json, out)
        g = out["summary"]["grad_std"]
        print(f"linear max {g['linear_max']:.4f} < bumper min {g['bumper_min']:.4f}: {g['separates']}; "
              f"Spearman(gap, grad_std) {g['spearman_gap_vs_score']:.3f}; "
              f"{out['score_seconds_per_record']:.1f} s per record", file=sys.stderr)
        return 0
    if args.specimen:  # the restoring-force form on a server record: force from motion
        args.signal = args.signal or "f_meas_n"
        args.input = args.input or "z_meas_m"
        args.signal_lags = 0 if args.signal_lags is None else args.signal_lags
    if not args.file or not args.signal:
        raise ConfigError("give FILE --signal COLUMN, FILE --specimen, or --demo lanl-frame")
    import csv

    with open(args.file, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ConfigError(f"{args.file}: no rows")
    for col in (args.signal, args.input):
        if col and col not in rows[0]:
            raise ConfigError(f"{args.file}: no column '{col}' (columns: {', '.join(rows[0])})")
    import numpy as np

    def column(name: str) -> np.ndarray:
        try:
            return np.array([float(r[name]) for r in rows])
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{args.file}: column '{name}' holds a value that is not a number ({exc})") from exc

    y = column(args.signal)
    u = column(args.input) if args.input else None
    keep = np.isfinite(y) & (np.isfinite(u) if u is not None else True)
    y, u = y[keep], (u[keep] if u is not None else None)
    from .analysis import baselines

    settings = Settings(lags=args.lags, stride=args.stride, seeds=seeds, signal_lags=args.signal_lags, l2=args.l2)
    try:
        sc = score(y, u, settings)
    except ValueError as exc:
        raise ConfigError(f"{args.file}: {exc}") from exc
    out = {"file": args.file, "signal": args.signal, "input": args.input, "samples": int(len(y)), **sc.as_dict()}
    if args.reference:
        with open(args.reference, newline="") as fh:
            ref = np.array([float(r[args.signal]) for r in csv.DictReader(fh)])
        out["ar5_residual_ratio"] = baselines.ar_residual_ratio(y, ref[np.isfinite(ref)])
    if u is not None:
        out["coherence_deficit"] = baselines.coherence_deficit(u, y, 1.0, (0.0, 0.5))
    out["signal_lags"] = settings.own_lags
    out["lags"], out["stride"] = settings.lags, settings.stride
    if sc.validation_nmse > 0.5:
        out["warning"] = (f"the network explains only {max(0.0, 1 - sc.validation_nmse):.0%} of the signal's held-out "
                          "variance: it is mostly noise here, and a low grad_std says the model found no structure, "
                          "linear or not")
        print(f"warning: {out['warning']}", file=sys.stderr)
    if args.plots:
        Path(args.plots).mkdir(parents=True, exist_ok=True)
        histograms(sc, Path(args.plots) / f"gradients_{Path(args.file).stem}.png", Path(args.file).name)
    _write_json(args.json, out)
    print(f"{args.file}: grad_std {sc.grad_std:.4f}, pooled over seeds {sc.grad_std_pooled:.4f}; held-out NMSE "
          f"network {sc.validation_nmse:.2g}, linear {sc.linear_nmse:.2g} ({len(y)} samples)", file=sys.stderr)
    return 0


def cmd_accuracy(args: argparse.Namespace) -> int:
    from .accuracy import accuracy_report

    _write_json(args.json, accuracy_report(_scenario_from_args(args)))
    return 0


def cmd_scenario(args: argparse.Namespace) -> int:
    scenario = _scenario_from_args(args)
    print(dump_toml(to_mapping(scenario)), end="")
    return 0


def dump_toml(data: dict[str, Any], prefix: str = "") -> str:
    """A small TOML writer for scenario tables (scalars, strings, arrays, sub-tables)."""
    lines, tables = [], []
    for key, value in data.items():
        if isinstance(value, dict):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {json.dumps(value)}")
    text = "\n".join(lines) + ("\n" if lines else "")
    for key, value in tables:
        name = f"{prefix}{key}"
        text += f"\n[{name}]\n" + dump_toml(value, name + ".")
    return text


def bench_actuators(steps: int = 4000) -> list[dict[str, Any]]:
    """Cost (us) of one 1 kHz actuator step, per actuator and motion model, on a 0.25 Hz heave."""
    import math

    from .transfer import make_actuator

    cases = [("ideal", {}), ("second-order", {}), ("stewart", {})]
    cases += [(arm, {"motion_model": m}) for arm in ("kr16", "irb120") for m in ("independent", "pd", "computed-torque")]
    out = []
    for name, opts in cases:
        act = make_actuator(name, 0.001, **opts)
        act.reset(0.1)
        refs = [0.1 - 0.005 * (1.0 - math.cos(2.0 * math.pi * 0.25 * k * 0.001)) for k in range(1, steps + 1)]
        t0 = time.perf_counter()
        for r in refs:
            act.step(0.001, r)
        cost = (time.perf_counter() - t0) / steps * 1e6
        out.append({"actuator": name, **opts, "us_per_step": cost})
    return out


def cmd_bench_latency(args: argparse.Namespace) -> int:
    import asyncio

    from .latency import report, run_latency

    if bool(args.target) == bool(args.emulate):
        raise ConfigError("bench latency takes either --target ROBOT[:PORT] (a real KR C4) or --emulate")
    actuator = args.actuator or "ideal"
    robot, port = _host_port(args.target, 49152) if args.target else ("127.0.0.1", 0)
    opts = {"motion_model": args.motion_model} if actuator in ("kr16", "irb120") else {}
    run = asyncio.run(run_latency(args.duration, args.emulate, robot, port, actuator, args.pre_delay_ms,
                                  args.post_delay_ms, actuator_options=opts))
    out = report(run, args.expect_ms, args.tolerance_ms)
    out["actuator"] = actuator if args.emulate else "real robot"
    if args.plots:
        from .plots import latency_trace

        out["plots"] = [str(latency_trace(run["result"], Path(args.plots) / "latency_command_vs_measured.png"))]
    _write_json(args.json, out)
    axes = ", ".join(f"{k} {v['delay_ms']:.2f} ms" for k, v in out["axes"].items())
    print(f"total delay {out['estimated_delay_ms']:.2f} ms ({axes}); {out['packets']} packets, lost {out['lost']}, "
          f"late {out['late']}; expected {args.expect_ms:g} +- {args.tolerance_ms:g} ms: {out['verdict']}",
          file=sys.stderr)
    return 0 if out["verdict"] == "PASS" else 1


def cmd_bench(args: argparse.Namespace) -> int:
    if args.repeat < 1:
        raise ConfigError(f"--repeat must be at least 1, got {args.repeat}")
    if args.what == "latency":
        return cmd_bench_latency(args)
    if args.what == "rsi":
        from .rsi.bench import run as bench_rsi

        _write_json(args.json, bench_rsi(args.datagrams))
        return 0
    if args.what == "nonlinearity":
        from .analysis.bench import run as bench_nonlinearity

        out = bench_nonlinearity(args.repeat)
        _write_json(args.json, out)
        print(f"{out['score_s_per_record']:.1f} s to score one 8192-sample record "
              f"({out['seeds']} networks)", file=sys.stderr)
        return 0
    if args.what == "actuators":
        _write_json(args.json, {"benchmark": "one 1 kHz actuator step (us), 4000 steps of a 0.25 Hz heave",
                                "results": bench_actuators()})
        return 0
    args.actuator = args.actuator or "second-order"
    cmd = [sys.executable, "-m", "rthshil", "virtual", "--scenario", args.scenario,
           "--actuator", args.actuator, "--delay-ms", str(args.delay_ms), "--trials", str(args.trials),
           "--quiet", "--json", "-"]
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
                     "simulated_s": result["simulated_s"]})
    best = min(runs, key=lambda r: r["process_wall_s"])
    _write_json(args.json, {
        "benchmark": "virtual campaign, one process, start-up included",
        "command": " ".join(cmd[1:]),
        "trials": args.trials,
        "simulated_s": best["simulated_s"],
        "process_wall_s": best["process_wall_s"],
        "realtime_factor": best["simulated_s"] / best["process_wall_s"],
        "realtime_factor_excluding_startup": best["simulated_s"] / best["in_process_wall_s"],
        "runs": runs,
        "target_realtime_factor": 20 if args.actuator in ("kr16", "irb120", "stewart") else 50,
    })
    return 0


def cmd_loopback(args: argparse.Namespace) -> int:
    import asyncio

    from .loopback import print_line, run_loopback

    scenario = _scenario_from_args(args)
    opts = {"motion_model": args.motion_model} if args.actuator in ("kr16", "irb120") else {}
    if args.can and args.can != "virtual":
        raise ConfigError("this loopback runs in one process on python-can's virtual bus; for a kernel bus run "
                          "rthshil serve --task rths --can socketcan:vcan0 and rsi-emulator --can socketcan:vcan0")
    print(f"rthshil loopback: {scenario.name}, {args.actuator}, tau = {args.delay_ms:g} ms each side, "
          f"{args.trials} trials (RSI over UDP 127.0.0.1, CAN on the virtual bus)", file=sys.stderr)
    result = asyncio.run(run_loopback(scenario, args.actuator, args.delay_ms, args.trials, opts, args.record,
                                      args.settle_s, args.return_s, None if args.quiet else print_line))
    out = result.as_dict()
    if args.plots:
        from . import plots

        d = Path(args.plots)
        d.mkdir(parents=True, exist_ok=True)
        c = result.campaign
        out["plots"] = [str(plots.fig4(c, c.reference, d / "loopback_fig4_interface.png")),
                        str(plots.fig5b([("loopback", c)], d / "loopback_convergence.png")),
                        str(plots.tracking_error([("loopback", c)], d / "loopback_tracking_error.png"))]
    _write_json(args.json, out)
    t = out["trials"]
    print(f"loopback: {len(t)} trials, e_rms_rel {t[0]['e_rms_rel']:.3e} -> {t[-1]['e_rms_rel']:.3e}, "
          f"late packets {out['late_packets']}, RSI timeouts {out['rsi_timeouts']}, "
          f"reply p99 {out['latency'].get('p99_us')} us", file=sys.stderr)
    return 1 if out.get("fault") else 0


def cmd_doctor(args: argparse.Namespace) -> int:
    from .doctor import run_doctor

    d = run_doctor(args.config, args.offline)
    for f in d.findings:
        if f.ok:
            print(f"  ok       {f.what}")
        else:
            print(f"  PROBLEM  {f.what}\n           fix: {f.fix}")
    n = len(d.problems)
    print(f"{'no problems' if n == 0 else f'{n} problem(s)'}"
          f"{' (host not checked: --offline)' if args.offline else ''}")
    return 1 if n else 0


def _host_port(text: str, default_port: int) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep:
        return text, default_port
    try:
        return host, int(port)
    except ValueError:
        raise ConfigError(f"'{text}' is not HOST:PORT") from None


def cmd_serve(args: argparse.Namespace) -> int:
    import asyncio
    import signal

    from .rsi import realtime
    from .rsi.ethernet import load_ethernet_config
    from .rsi.recorder import Recorder
    from .rsi.server import RsiServer, serve
    from .rsi.settings import load_serve_config
    from .rsi.tasks import HoldTask, RthsTask, SineTask

    cfg = load_serve_config(args.config)
    srv = cfg.server
    eth_path = args.ethernet_config or (cfg.path(srv.ethernet_config) if srv.ethernet_config else None)
    eth = load_ethernet_config(eth_path)
    host, port = _host_port(args.listen, eth.port) if args.listen else (srv.listen, eth.port)
    robot = args.robot or srv.robot
    report = realtime.apply(cfg.realtime.priority, cfg.realtime.cpus, cfg.realtime.lock_memory)

    async def run() -> dict:
        sensor = bus = None
        if args.task == "hold":
            task = HoldTask(args.duration)
        elif args.task == "sine":
            task = SineTask(cfg.sine)
        else:
            import can

            from ftsensor import FTSensor

            iface, _, channel = (args.can or f"{cfg.sensor.interface}:{cfg.sensor.channel}").partition(":")
            bus = can.Bus(interface=iface, channel=channel)
            sensor = FTSensor(bus, cfg.sensor.base_id, rate_hz=cfg.sensor.rate_hz)
            await sensor.start()
            if cfg.sensor.tare_samples:
                await sensor.tare(cfg.sensor.tare_samples)
            scenario = load_scenario(args.scenario or cfg.experiment.scenario)
            task = RthsTask(scenario, sensor, args.trials or cfg.experiment.trials, cfg.experiment.settle_s,
                            cfg.experiment.return_s, cfg.sensor.force)
        record = args.record or (str(cfg.path(srv.record_dir) / f"serve-{args.task}-{time.strftime('%Y%m%d-%H%M%S')}.csv")
                                 if args.task == "rths" else None)
        recorder = Recorder(record) if record else None
        server = RsiServer(eth, task, robot, cfg.limits, srv.cycle_ms * 1e-3, srv.watchdog_ms * 1e-3, recorder,
                           srv.message)
        loop = asyncio.get_running_loop()
        main_task = asyncio.current_task()
        try:
            loop.add_signal_handler(signal.SIGINT, main_task.cancel)  # type: ignore[union-attr]
            loop.add_signal_handler(signal.SIGTERM, main_task.cancel)  # type: ignore[union-attr]
        except (NotImplementedError, RuntimeError):
            pass
        print(f"rthshil serve: task {args.task} on {host}:{port}, robot {robot}, SENTYPE {eth.sentype}, "
              f"Ethernet config {eth.path}", file=sys.stderr)
        try:
            summary = await serve(server, host, port, args.duration)
        except asyncio.CancelledError:
            server.thaw()
            if recorder is not None:
                recorder.close()
            summary = server.summary() | {"interrupted": True}
        finally:
            if sensor is not None:
                await sensor.stop()
                summary_sensor = dict(sensor.counters)
            if bus is not None:
                bus.shutdown()
        if sensor is not None:
            summary["sensor"] = summary_sensor
        summary["record"] = record
        summary["realtime"] = report
        return summary

    summary = asyncio.run(run())
    _write_json(args.json, summary)
    return 1 if summary.get("fault") else 0


# -- parser ----------------------------------------------------------------------------
def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="kist-table1",
                   help=f"built-in ({', '.join(BUILTIN)}) or a scenario TOML file (default kist-table1)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override any scenario field by its dotted name, e.g. --set npc.gd_kg_per_s=400")


def build_parser() -> argparse.ArgumentParser:
    from .integrators import METHODS
    from .transfer import ACTUATORS

    parser = argparse.ArgumentParser(prog="rthshil", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("reference", help="monolithic reference solution of a scenario")
    _add_scenario_args(p)
    p.add_argument("--csv", help="write t,z,zdot,y,F at the integrator rate")
    p.add_argument("--json", help="write the check values (default: stdout)")
    p.add_argument("--method", default="Radau", choices=("Radau", "BDF", "LSODA", "DOP853"))
    p.add_argument("--rtol", type=float, default=1e-10)
    p.set_defaults(func=cmd_reference)

    p = sub.add_parser("virtual", help="virtual RTHS experiment: trials of ILC + NPC")
    _add_scenario_args(p)
    p.add_argument("--actuator", default="second-order",
                   help=f"one of {', '.join(ACTUATORS)}, or a comma list to compare (Fig. 6)")
    p.add_argument("--motion-model", default="independent", choices=("independent", "pd", "computed-torque"),
                   help="joint-space motion model of the kr16 and irb120 arms")
    p.add_argument("--delay-ms", type=float, default=10.0, help="tau on each side (total 2 tau)")
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--lp", type=float, help="ILC learning gain Lp")
    p.add_argument("--fq-cut", type=float, help="zero-phase low-pass Q with this cutoff (Hz)")
    p.add_argument("--q-scalar", type=float, help="scalar Q in (0, 1] instead of the low-pass")
    p.add_argument("--kp", type=float, help="task-space P gain")
    p.add_argument("--no-npc", action="store_true", help="switch the passivity controller off")
    p.add_argument("--no-ilc", action="store_true", help="switch learning off (every trial is trial 1)")
    p.add_argument("--integrator", choices=METHODS)
    p.add_argument("--wn-hz", type=float, default=20.0, help="second-order actuator natural frequency")
    p.add_argument("--zeta", type=float, default=0.7, help="second-order actuator damping ratio")
    p.add_argument("--sweep-delays", help="comma list of tau in ms, each optionally :fQ,cut, e.g. 10,60,60:2")
    p.add_argument("--json", help="result file ('-' for stdout)")
    p.add_argument("--plots", help="folder for the PNG figures (needs rthshil[plot])")
    p.add_argument("--quiet", action="store_true", help="no per-trial progress lines")
    p.add_argument("--record", help="write the last trial per cycle, in the server's record format (CSV)")
    p.set_defaults(func=cmd_virtual)

    p = sub.add_parser("nonlinearity", help="nonlinearity from the gradients of a fitted network")
    p.add_argument("file", nargs="?", help="a CSV file or a recorded RTHS run")
    p.add_argument("--demo", choices=("lanl-frame",), help="the simulated Los Alamos frame, every state")
    p.add_argument("--signal", help="the column to predict one step ahead")
    p.add_argument("--input", help="an exogenous input column (optional)")
    p.add_argument("--specimen", action="store_true",
                   help="a server record: the specimen's force from its motion (f_meas_n from z_meas_m, --signal-lags 0)")
    p.add_argument("--lags", type=int, default=8)
    p.add_argument("--signal-lags", type=int, help="lags of the signal itself (default: --lags; 0: from the input alone)")
    p.add_argument("--stride", type=int, default=1, help="samples between lags (default 1)")
    p.add_argument("--seeds", type=int, default=3, help="networks trained from this many seeds")
    p.add_argument("--l2", type=float, default=1e-3, help="weight decay of the networks")
    p.add_argument("--reference", help="a baseline CSV for the AR(5) residual test")
    p.add_argument("--json", help="result file (default: stdout)")
    p.add_argument("--plots", help="folder for gradient histograms (PNG)")
    p.set_defaults(func=cmd_nonlinearity)

    p = sub.add_parser("accuracy", help="integrator and specimen sub-step accuracy study")
    _add_scenario_args(p)
    p.add_argument("--json", help="result file (default: stdout)")
    p.set_defaults(func=cmd_accuracy)

    p = sub.add_parser("scenario", help="print a scenario as TOML (a starting point for your own)")
    _add_scenario_args(p)
    p.set_defaults(func=cmd_scenario)

    p = sub.add_parser("loopback", help="the fully emulated experiment: server + emulator + sensor, real UDP and CAN")
    _add_scenario_args(p)
    p.add_argument("--actuator", default="kr16", choices=ACTUATORS)
    p.add_argument("--motion-model", default="independent", choices=("independent", "pd", "computed-torque"))
    p.add_argument("--delay-ms", type=float, default=10.0, help="pre- and post-processing delay, each side")
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--settle-s", type=float, default=0.5, help="rest at the start pose before each trial")
    p.add_argument("--return-s", type=float, default=1.0, help="return to the start pose after each trial")
    p.add_argument("--can", default="virtual", help="virtual (in one process)")
    p.add_argument("--record", help="per-cycle CSV record of the server")
    p.add_argument("--json", help="result file ('-' for stdout)")
    p.add_argument("--plots", help="folder for the PNG figures")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_loopback)

    p = sub.add_parser("doctor", help="check that the cell's TOML, Ethernet XML, signal flow and KRL agree; and the host")
    p.add_argument("--config", required=True, help="the cell's TOML, e.g. deploy/rthshil.toml")
    p.add_argument("--offline", action="store_true", help="check the files only, not this host")
    p.set_defaults(func=cmd_doctor)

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
    p.add_argument("--json", help="summary file (default: stdout)")
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("bench", help="benchmarks that print JSON")
    p.add_argument("what", choices=("virtual", "actuators", "rsi", "latency", "nonlinearity"))
    p.add_argument("--datagrams", type=int, default=2500, help="rsi: datagrams sent at 4 ms")
    p.add_argument("--target", help="latency: the KR C4's address and the port to listen on, ROBOT[:PORT]")
    p.add_argument("--emulate", action="store_true", help="latency: run against the emulator")
    p.add_argument("--motion-model", default="independent", choices=("independent", "pd", "computed-torque"))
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
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"rthshil: configuration error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rthshil: interrupted", file=sys.stderr)
        return 130
