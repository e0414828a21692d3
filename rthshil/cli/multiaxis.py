"""``rthshil virtual`` and ``rthshil loopback`` on a multi-axis scenario (``--scenario kist-table1-3d``)."""

from __future__ import annotations

import argparse
import sys
import time

from ..base.config import ConfigError
from ..base.jsonfile import write_json
from ..control.trials import TrialResult
from .common import (
    apply_realtime,
    controller_overrides,
    health_from_args,
    link_summary,
    monitor_launcher,
    options_for,
    period_from_args,
    run_job,
)


def _unsupported(args: argparse.Namespace, loopback: bool = False) -> list[str]:
    """The one-axis options a multi-axis run does not take."""
    flags = {"--touch-off": args.touch_off, "--plots": args.plots}
    if loopback:
        flags.update({"--space axis": args.space == "axis"})
    else:
        flags["--sweep-delays"] = args.sweep_delays
    given = [flag for flag, value in flags.items() if value]
    return given


def multi_axis_scenario(args: argparse.Namespace):
    from ..model.multiscenario import load_multi_axis_scenario
    from ..model.overrides import apply_overrides
    from ..model.period import CommandPeriod

    overrides = controller_overrides(args)
    if args.ilc_coupling:
        overrides["ilc_coupling"] = args.ilc_coupling
    scenario = load_multi_axis_scenario(args.scenario)
    steps = CommandPeriod(period_from_args(args).cycle_s, scenario.solver.dt_s).steps
    if steps != scenario.solver.command_every:
        overrides.setdefault("solver.command_every", steps)
    return apply_overrides(scenario, overrides) if overrides else scenario


def print_trial(result: TrialResult, extra: str = "") -> None:
    axes = "  ".join(f"{a} {v:.3e}" for a, v in (result.e_rms_rel_axes or {}).items())
    print(f"trial {result.trial:3d}  e_rms_rel {result.e_rms_rel:.3e}  ({axes})" + extra
          + ("" if result.stable else f"  UNSTABLE: {result.reason}"), file=sys.stderr, flush=True)


def run_multi_axis_virtual(args: argparse.Namespace) -> int:
    from ..control.multirecord import columns, formats, rows
    from ..control.record import RecordWriter
    from ..studies.multivirtual import convergence, run_multi_axis_campaign
    from ..transfer.settings import TransferSettings

    bad = _unsupported(args)
    if bad:
        raise ConfigError(f"{', '.join(bad)}: not for a multi-axis scenario (one campaign, one robot model)")
    t_start = time.perf_counter()
    scenario = multi_axis_scenario(args)
    name = args.actuator or scenario.transfer.actuator or "second-order"
    if "," in name:
        raise ConfigError(f"--actuator {name}: a multi-axis run takes one robot model (an arm, or a 1-D model per axis)")
    options = options_for(name, args, args.wn_hz, args.zeta)
    transfer = TransferSettings.of_defaults(scenario.transfer, name, None if args.delay_ms is None
                                            else args.delay_ms * 1e-3, args.motion_model, options=options)
    writer = RecordWriter(args.record, columns(scenario.axes), formats(scenario.axes)) if args.record else None

    def on_trial(result: TrialResult, rec) -> None:
        if writer is not None:
            writer.write(rows(rec, result.trial, (result.trial - 1) * scenario.trial_duration_s))
            writer.sync()

    try:
        result = run_multi_axis_campaign(scenario, transfer, args.trials, progress=None if args.quiet else print_trial,
                                         on_trial=on_trial)
    finally:
        if writer is not None:
            writer.close()
    out = result.as_dict()
    out["convergence_axes"] = convergence(result.trials)
    out["command_period_s"] = scenario.solver.command_period_s
    out["wall_s"] = time.perf_counter() - t_start
    write_json(args.json, out)
    if result.fault:
        print(f"rthshil virtual: {result.fault}", file=sys.stderr)
    last = result.trials[-1]
    print(f"{scenario.name}: {len(result.trials)} trials over {', '.join(scenario.axes)}, final e_rms_rel "
          f"{last.e_rms_rel:.3e}; {out['simulated_s']:.0f} s simulated in {out['wall_s']:.2f} s", file=sys.stderr)
    return 1 if result.diverged else 0


def run_multi_axis_loopback_cli(args: argparse.Namespace) -> int:
    from ..lab.loopback import loopback_transfer
    from ..lab.multiloopback import run_multi_axis_loopback

    bad = _unsupported(args, loopback=True)
    if bad:
        raise ConfigError(f"{', '.join(bad)}: not for a multi-axis scenario (Cartesian corrections, one campaign)")
    if args.can != "virtual":
        raise ConfigError("this loopback runs in one process on python-can's virtual bus")
    scenario = multi_axis_scenario(args)
    period = period_from_args(args)
    transfer = loopback_transfer(scenario, args.actuator, None if args.delay_ms is None else args.delay_ms * 1e-3,
                                 args.motion_model, period)
    print(f"rthshil loopback: {scenario.name} over {', '.join(scenario.axes)}, {transfer.actuator}, tau = "
          f"{transfer.pre_delay_s * 1e3:g} + {transfer.post_delay_s * 1e3:g} ms, {args.trials} trials, cycle "
          f"{period.cycle_ms:g} ms", file=sys.stderr)
    realtime_report = apply_realtime(args)
    launcher = monitor_launcher(args)
    monitor = None
    if launcher is not None:
        def monitor(server, emulator):
            return launcher.start(server, scenario.name, None)
    result = run_job(run_multi_axis_loopback(
        scenario, transfer, args.trials, period, args.record, args.settle_s, args.return_s,
        None if args.quiet else print_trial, timeout=args.timeout, monitor=monitor, health=health_from_args(args)),
        launcher, args)
    if result is None:
        return 1
    out = result.as_dict()
    if launcher is not None:
        out["monitor"] = launcher.summary()
    if realtime_report is not None:
        out["realtime"] = realtime_report
    write_json(args.json, out)
    t = result.campaign.trials
    print(f"loopback: {len(t)} trials over {', '.join(scenario.axes)}, e_rms_rel {t[0].e_rms_rel:.3e} -> "
          f"{t[-1].e_rms_rel:.3e}, " + link_summary(out), file=sys.stderr)
    return 1 if out.get("fault") else 0
