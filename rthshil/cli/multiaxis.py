"""``rthshil virtual --scenario kist-table1-3d``: the virtual experiment of a multi-axis scenario."""

from __future__ import annotations

import argparse
import sys
import time

from ..base.config import ConfigError
from ..base.jsonfile import write_json
from .common import controller_overrides, is_arm, options_for, period_from_args


def _unsupported(args: argparse.Namespace) -> list[str]:
    """The one-axis options a multi-axis run does not take."""
    flags = {"--touch-off": args.touch_off, "--sweep-delays": args.sweep_delays, "--plots": args.plots,
             "--motion-model": args.motion_model}
    given = [flag for flag, value in flags.items() if value]
    if args.ilc == "auto":
        given.append("--ilc auto")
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


def print_trial(result: dict) -> None:
    axes = "  ".join(f"{a} {v:.3e}" for a, v in result["e_rms_rel_axes"].items())
    print(f"trial {result['trial']:3d}  e_rms_rel {result['e_rms_rel']:.3e}  ({axes})"
          + ("" if result["stable"] else f"  UNSTABLE: {result['reason']}"), file=sys.stderr)


def run_multi_axis_virtual(args: argparse.Namespace) -> int:
    from ..control.multirecord import columns, formats, rows
    from ..control.record import RecordWriter
    from ..studies.multivirtual import convergence, run_multi_axis_campaign
    from ..transfer.settings import TransferSettings

    bad = _unsupported(args)
    if bad:
        raise ConfigError(f"{', '.join(bad)}: not for a multi-axis scenario (one 1-D actuator per axis, one campaign)")
    t_start = time.perf_counter()
    scenario = multi_axis_scenario(args)
    name = args.actuator or scenario.transfer.actuator or "second-order"
    if "," in name or is_arm(name):
        raise ConfigError(f"--actuator {name}: a multi-axis virtual run takes one 1-D actuator model for every axis "
                          "(the arms move all six axes in the emulator: rthshil loopback)")
    options = options_for(name, args, args.wn_hz, args.zeta)
    transfer = TransferSettings.of_defaults(scenario.transfer, name, None if args.delay_ms is None
                                            else args.delay_ms * 1e-3, options=options)
    writer = RecordWriter(args.record, columns(scenario.axes), formats(scenario.axes)) if args.record else None

    def on_trial(result: dict, rec) -> None:
        if writer is not None:
            writer.write(rows(rec, result["trial"], (result["trial"] - 1) * scenario.trial_duration_s))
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
          f"{last['e_rms_rel']:.3e}; {out['simulated_s']:.0f} s simulated in {out['wall_s']:.2f} s", file=sys.stderr)
    return 1 if result.diverged else 0
