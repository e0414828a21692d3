"""``rthshil loopback``: the fully emulated experiment, server + emulator + sensor in one process."""

from __future__ import annotations

import argparse
import sys

from ..base.cliargs import count, non_negative, number, output_file, output_folder, positive
from ..base.config import ConfigError
from ..base.jsonfile import write_json
from ..rsi.settings import TrialHealth
from ..transfer.registry import ACTUATORS
from .common import (
    add_controller_args,
    add_coupling_arg,
    add_cycle_arg,
    add_monitor_args,
    add_motion_model_arg,
    add_scenario_args,
    add_touch_off_arg,
    apply_realtime,
    controlled_scenario,
    health_from_args,
    link_summary,
    monitor_launcher,
    period_from_args,
    run_job,
)


def add_parser(sub) -> None:
    p = sub.add_parser("loopback", help="the fully emulated experiment: server + emulator + sensor, real UDP and CAN")
    add_scenario_args(p)
    p.add_argument("--actuator", choices=ACTUATORS, help="default: the scenario's [transfer], else kr16")
    add_motion_model_arg(p)
    p.add_argument("--delay-ms", type=non_negative,
                   help="pre- and post-processing delay, each side; default: the scenario's [transfer], else 10")
    p.add_argument("--trials", type=count, default=20)
    add_cycle_arg(p)
    p.add_argument("--settle-s", type=non_negative, default=0.5, help="rest at the start pose before each trial")
    p.add_argument("--return-s", type=non_negative, default=1.0, help="return to the start pose after each trial")
    p.add_argument("--space", default="cartesian", choices=("cartesian", "axis"),
                   help="corrections over RSI: Cartesian RKorr, or axis corrections AK (an arm; IK on the PC)")
    p.add_argument("--can", default="virtual", help="virtual (in one process)")
    p.add_argument("--record", type=output_file, help="per-cycle CSV record of the server")
    p.add_argument("--json", type=output_file, help="result file ('-' for stdout)")
    p.add_argument("--plots", type=output_folder, help="folder for the PNG figures")
    p.add_argument("--realtime-priority", type=number(int, 1, 99), metavar="N",
                   help="SCHED_FIFO priority for the process and its threads, where permitted (reported in the JSON)")
    share = number(above=0.0, maximum=1.0)
    p.add_argument("--max-late-share", type=share, default=TrialHealth.max_late_share, metavar="SHARE",
                   help="a trial with more of its cycles late or missed than this share is run again, not learned "
                        "from ([experiment.health]; a busy machine may need more)")
    p.add_argument("--max-stale-share", type=share, default=TrialHealth.max_stale_force_share, metavar="SHARE",
                   help="the same for the share of its 1 ms steps whose force sample was stale")
    p.add_argument("--max-late-run-ms", type=positive, default=TrialHealth.max_late_run_s * 1e3, metavar="MS",
                   help="a trial with a run of late or missed cycles longer than this is run again, not learned from")
    p.add_argument("--timeout", type=count, default=100,
                   help="late packets in a row before the emulated controller stops with RSITimeout (as a KR C4 does)")
    p.add_argument("--quiet", action="store_true")
    add_controller_args(p, learning=False)
    add_touch_off_arg(p)
    add_monitor_args(p)
    add_coupling_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..control.trials import print_progress
    from ..lab.loopback import loopback_transfer, run_loopback
    from ..model.multiscenario import is_multi_axis

    if is_multi_axis(args.scenario):
        from .multiaxis import run_multi_axis_loopback_cli

        return run_multi_axis_loopback_cli(args)
    if args.ilc_coupling:
        raise ConfigError("--ilc-coupling is for a multi-axis scenario (kist-table1-3d, or a file that names its axes)")
    scenario = controlled_scenario(args)
    period = period_from_args(args)
    transfer = loopback_transfer(scenario, args.actuator, None if args.delay_ms is None else args.delay_ms * 1e-3,
                                 args.motion_model, period, args.space)
    if args.can != "virtual":
        raise ConfigError("this loopback runs in one process on python-can's virtual bus; for a kernel bus run "
                          "rthshil serve --task rths --can socketcan:vcan0 and rsi-emulator --can socketcan:vcan0")
    print(f"rthshil loopback: {scenario.name}, {transfer.actuator}, tau = {transfer.pre_delay_s * 1e3:g} + "
          f"{transfer.post_delay_s * 1e3:g} ms, {args.trials} trials, cycle {period.cycle_ms:g} ms (RSI over UDP "
          "127.0.0.1, CAN on the virtual bus)", file=sys.stderr)
    realtime_report = apply_realtime(args)
    launcher = monitor_launcher(args)  # its address checked before anything starts
    monitor = None
    if launcher is not None:
        from ..model.refcache import reference_at_command_period
        from ..model.scenario import at_command_period

        reference = reference_at_command_period(at_command_period(scenario, period))

        def monitor(server, emulator):
            return launcher.start(server, scenario.name, reference)
    result = run_job(run_loopback(scenario, transfer, args.trials, period, args.record, args.settle_s,
                                  args.return_s, None if args.quiet else print_progress,
                                  timeout=args.timeout, space=args.space, monitor=monitor,
                                  health=health_from_args(args), touch_off=args.touch_off), launcher, args)
    if result is None:
        return 1
    out = result.as_dict()
    if launcher is not None:
        out["monitor"] = launcher.summary()
    if realtime_report is not None:
        out["realtime"] = realtime_report
    if args.plots:
        from ..studies.plots import campaign_figures

        out["plots"] = campaign_figures([("loopback", result.campaign)], args.plots, prefix="loopback_")
    write_json(args.json, out)
    t = out["trials"]
    print(f"loopback: {len(t)} trials, e_rms_rel {t[0]['e_rms_rel']:.3e} -> {t[-1]['e_rms_rel']:.3e}, "
          + link_summary(out), file=sys.stderr)
    return 1 if out.get("fault") else 0
