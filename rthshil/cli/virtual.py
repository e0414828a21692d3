"""``rthshil virtual``: the virtual RTHS experiment, one campaign or a sweep (Figs. 4-6)."""

from __future__ import annotations

import argparse
import sys
import time

from ..base.cliargs import count, non_negative, output_file, output_folder, positive
from ..base.config import ConfigError
from ..base.jsonfile import write_json
from ..transfer.registry import ACTUATORS
from .common import (
    add_controller_args,
    add_coupling_arg,
    add_cycle_arg,
    add_motion_model_arg,
    add_scenario_args,
    add_touch_off_arg,
    check_actuators,
    controlled_scenario,
    is_arm,
    options_for,
    period_from_args,
)


def add_parser(sub) -> None:
    p = sub.add_parser("virtual", help="virtual RTHS experiment: trials of ILC + NPC")
    add_scenario_args(p)
    p.add_argument("--actuator",
                   help=f"one of {', '.join(ACTUATORS)}, or a comma list to compare (Fig. 6); default: the "
                        "scenario's [transfer], else second-order")
    add_motion_model_arg(p)
    p.add_argument("--delay-ms", type=non_negative,
                   help="tau on each side (total 2 tau); default: the scenario's [transfer], else 10")
    p.add_argument("--trials", type=count, default=20)
    add_cycle_arg(p)
    add_controller_args(p)
    p.add_argument("--wn-hz", type=positive, default=20.0, help="second-order actuator natural frequency")
    p.add_argument("--zeta", type=positive, default=0.7, help="second-order actuator damping ratio")
    p.add_argument("--sweep-delays", help="comma list of tau in ms, each optionally :fQ,cut, e.g. 10,60,60:2")
    p.add_argument("--json", type=output_file, help="result file ('-' for stdout)")
    p.add_argument("--plots", type=output_folder, help="folder for the PNG figures (needs rthshil[plot])")
    p.add_argument("--quiet", action="store_true", help="no per-trial progress lines")
    p.add_argument("--record", type=output_file, help="write every trial per cycle, in the server's record format (CSV)")
    add_touch_off_arg(p)
    add_coupling_arg(p)
    p.set_defaults(func=run)


def sweep_entries(text: str) -> list[tuple[float, float | None]]:
    """``10,60,60:2`` as [(tau_s, q_cut_hz | None), ...]."""
    out = []
    for item in text.split(","):
        delay, _, cut = item.strip().partition(":")
        try:
            out.append((float(delay) * 1e-3, float(cut) if cut else None))
        except ValueError:
            raise ConfigError(f"--sweep-delays: '{item}' is not TAU_MS or TAU_MS:FQ_CUT_HZ") from None
    return out


def run(args: argparse.Namespace) -> int:
    from ..model.multiscenario import is_multi_axis

    if is_multi_axis(args.scenario):
        from .multiaxis import run_multi_axis_virtual

        return run_multi_axis_virtual(args)
    if args.ilc_coupling:
        raise ConfigError("--ilc-coupling is for a multi-axis scenario (kist-table1-3d, or a file that names its axes)")
    from ..control.trials import print_progress
    from ..model.scenario import at_command_period
    from ..studies.virtual import TouchOffRefused, run_virtual, virtual_runs, virtual_summary

    t_start = time.perf_counter()
    scenario = at_command_period(controlled_scenario(args), period_from_args(args))
    actuators = check_actuators(args.actuator or scenario.transfer.actuator or "second-order")
    delays = sweep_entries(args.sweep_delays) if args.sweep_delays else [
        (None if args.delay_ms is None else args.delay_ms * 1e-3, None)]
    runs = virtual_runs(scenario, actuators, delays, args.motion_model,
                        lambda a: options_for(a, args, args.wn_hz, args.zeta))
    try:
        results = run_virtual(runs, args.trials, args.record, None if args.quiet else print_progress,
                              announce=None if args.quiet else (lambda line: print(line, file=sys.stderr)),
                              touch_off=args.touch_off)
    except TouchOffRefused as exc:
        print(f"rthshil virtual: {exc}", file=sys.stderr)
        write_json(args.json, {"scenario": scenario.name, "fault": str(exc), "touch_off": exc.summary, "trials": []})
        return 1
    for label, result in results:
        if result.fault:
            print(f"rthshil: {label}: {result.fault}", file=sys.stderr)
    motion_model = (args.motion_model or scenario.transfer.motion_model or "independent"
                    if any(is_arm(a) for a in actuators) else None)
    out = virtual_summary(scenario, results, motion_model, time.perf_counter() - t_start)
    if args.plots:
        from ..studies.plots import campaign_figures

        out["plots"] = campaign_figures(results, args.plots, figure="fig6" if len(actuators) > 1 else "fig5")
    write_json(args.json, out)
    if args.json and args.json != "-":
        last = results[-1][1].trials[-1]
        print(f"{scenario.name}: {sum(len(r.trials) for _, r in results)} trials, final e_rms_rel "
              f"{last.e_rms_rel:.3e}; {out['simulated_s']:.0f} s simulated in {out['wall_s']:.2f} s "
              f"({out['simulated_s'] / out['wall_s']:.0f}x real time) -> {args.json}", file=sys.stderr)
    return 0
