"""``rthshil virtual``: the virtual RTHS experiment, one campaign or a sweep (Figs. 4-6)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ..actuators import ACTUATORS
from ..config import ConfigError
from ..integrators import METHODS
from ..overrides import apply_overrides
from ..scenario import at_command_period
from .common import (add_compensator_args, add_cycle_arg, add_motion_model_arg, add_scenario_args, check_actuators, is_arm, options_for,
                     positive, scenario_from_args, write_json)


def add_parser(sub) -> None:
    p = sub.add_parser("virtual", help="virtual RTHS experiment: trials of ILC + NPC")
    add_scenario_args(p)
    p.add_argument("--actuator",
                   help=f"one of {', '.join(ACTUATORS)}, or a comma list to compare (Fig. 6); default: the "
                        "scenario's [transfer], else second-order")
    add_motion_model_arg(p)
    p.add_argument("--delay-ms", type=float,
                   help="tau on each side (total 2 tau); default: the scenario's [transfer], else 10")
    p.add_argument("--trials", type=int, default=20)
    add_cycle_arg(p)
    p.add_argument("--lp", type=float, help="ILC learning gain Lp")
    p.add_argument("--fq-cut", type=float, help="zero-phase low-pass Q with this cutoff (Hz)")
    p.add_argument("--q-scalar", type=float, help="scalar Q in (0, 1] instead of the low-pass")
    p.add_argument("--kp", type=float, help="task-space P gain")
    p.add_argument("--no-npc", action="store_true", help="switch the passivity controller off")
    p.add_argument("--no-ilc", action="store_true", help="switch learning off (every trial is trial 1)")
    p.add_argument("--integrator", choices=METHODS)
    add_compensator_args(p)
    p.add_argument("--wn-hz", type=float, default=20.0, help="second-order actuator natural frequency")
    p.add_argument("--zeta", type=float, default=0.7, help="second-order actuator damping ratio")
    p.add_argument("--sweep-delays", help="comma list of tau in ms, each optionally :fQ,cut, e.g. 10,60,60:2")
    p.add_argument("--json", help="result file ('-' for stdout)")
    p.add_argument("--plots", help="folder for the PNG figures (needs rthshil[plot])")
    p.add_argument("--quiet", action="store_true", help="no per-trial progress lines")
    p.add_argument("--record", help="write every trial per cycle, in the server's record format (CSV)")
    p.set_defaults(func=run)


def sweep_entries(text: str) -> list[tuple[float, float | None]]:
    out = []
    for item in text.split(","):
        delay, _, cut = item.strip().partition(":")
        try:
            out.append((float(delay), float(cut) if cut else None))
        except ValueError:
            raise ConfigError(f"--sweep-delays: '{item}' is not TAU_MS or TAU_MS:FQ_CUT_HZ") from None
    return out


def run(args: argparse.Namespace) -> int:
    from ..record import RecordWriter, trial_rows
    from ..trials import print_progress
    from ..virtual import TransferSettings, run_campaign

    t_start = time.perf_counter()
    positive("--trials", args.trials)
    scenario = at_command_period(scenario_from_args(args), args.cycle_ms * 1e-3)
    actuators = check_actuators(args.actuator or scenario.transfer.actuator or "second-order")
    entries = sweep_entries(args.sweep_delays) if args.sweep_delays else [(args.delay_ms, None)]
    for delay_ms, _ in entries:
        if delay_ms is not None and not delay_ms >= 0:
            raise ConfigError(f"a delay must be zero or more ms, got {delay_ms:g}")
    progress = None if args.quiet else print_progress
    writer = RecordWriter(args.record) if args.record else None
    runs: list[tuple[str, Any]] = []
    try:
        for actuator in actuators:
            options = options_for(actuator, args)
            for delay_ms, cut in entries:
                sc = scenario
                transfer = TransferSettings.of(sc, actuator, None if delay_ms is None else delay_ms * 1e-3,
                                               args.motion_model, options)
                label = (f"tau = {delay_ms:g} ms" if delay_ms is not None else
                         f"tau = {transfer.pre_delay_s * 1e3:g} + {transfer.post_delay_s * 1e3:g} ms")
                if cut is not None:
                    sc = apply_overrides(scenario, {"ilc.q": "lowpass", "ilc.q_cut_hz": cut})
                    label += f", fQ,cut = {cut:g} Hz"
                elif sc.ilc.q == "lowpass":
                    label += f", fQ,cut = {sc.ilc.q_cut_hz:g} Hz"
                if len(actuators) > 1:
                    label = f"{actuator}, {label}"
                if progress and len(entries) * len(actuators) > 1:
                    print(f"-- {label}", file=sys.stderr)
                on_trial = None
                if writer is not None:  # every trial, in the server's record format
                    def on_trial(result, rec, sc=sc):
                        t0 = (result.trial - 1) * sc.trial_duration_s
                        writer.write(trial_rows(rec, result.trial, t0, (result.trial - 1) * sc.trial_cycles))
                        writer.sync()
                result = run_campaign(sc, transfer, args.trials, progress=progress, on_trial=on_trial)
                if result.fault:
                    print(f"rthshil: {label}: {result.fault}", file=sys.stderr)
                runs.append((label, result))
    finally:
        if writer is not None:
            writer.close()
    wall = time.perf_counter() - t_start
    results = [r.as_dict() | {"label": label} for label, r in runs]
    simulated = sum(r["simulated_s"] for r in results)
    out = results[0] if len(results) == 1 else {"scenario": scenario.name, "sweep": results}
    if any(is_arm(a) for a in actuators):
        out["motion_model"] = args.motion_model or scenario.transfer.motion_model or "independent"
    out["command_period_s"] = scenario.solver.command_period_s
    out["simulated_s"] = simulated
    out["wall_s"] = wall
    out["trials_wall_s"] = sum(r.wall_s for _, r in runs)  # the trials alone, without the set-up
    out["realtime_factor"] = simulated / wall if wall > 0 else None
    if args.plots:
        from .. import plots

        d = Path(args.plots)
        d.mkdir(parents=True, exist_ok=True)
        _, first = runs[0]
        fig = "fig6" if len(actuators) > 1 else "fig5"  # the paper's figure these reproduce
        out["plots"] = [
            str(plots.fig4(first, first.reference, d / "fig4_interface.png")),
            str(plots.fig5b(runs, d / f"{fig}b_convergence.png")),
            str(plots.tracking_error(runs, d / f"{fig}a_tracking_error.png")),
        ]
    write_json(args.json, out)
    if args.json and args.json != "-":
        last = results[-1]["trials"][-1]
        print(f"{scenario.name}: {sum(len(r['trials']) for r in results)} trials, "
              f"final e_rms_rel {last['e_rms_rel']:.3e}; {simulated:.0f} s simulated in {wall:.2f} s "
              f"({simulated / wall:.0f}x real time) -> {args.json}", file=sys.stderr)
    return 0
