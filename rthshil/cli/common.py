"""What the ``rthshil`` commands share: scenario, controller, actuator and cycle options.

Every option is parsed here, once, into the SI objects the layers below take (a scenario with
its overrides, a :class:`~rthshil.model.period.CommandPeriod`, actuator options): the units
change at the command line and nowhere else.
"""

from __future__ import annotations

import argparse
from typing import Any

from ..base.cliargs import non_negative, number, output_file, positive
from ..base.config import ConfigError
from ..model.overrides import apply_overrides, parse_assignments
from ..model.period import CommandPeriod
from ..model.scenario import BUILTIN, Scenario, load_scenario
from ..model.settings import MOTION_MODELS
from ..protocol.cycle import CYCLES_MS, DEFAULT_CYCLE_MS, rsi_period
from ..transfer.registry import ACTUATORS, actuator_kind, actuator_options


def add_scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="kist-table1",
                   help=f"built-in ({', '.join(BUILTIN)}) or a scenario TOML file (default kist-table1)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override any scenario field by its dotted name, e.g. --set npc.gd_kg_per_s=400")


def add_controller_args(p: argparse.ArgumentParser, learning: bool = True) -> None:
    """The hybrid loop's options that override scenario fields (:func:`scenario_from_args`);
    ``learning`` adds the ILC's gain and filter, the P gain, NPC/ILC switches and the integrator."""
    if learning:
        from ..model.integrators import METHODS

        p.add_argument("--lp", type=positive, help="ILC learning gain Lp")
        p.add_argument("--fq-cut", type=positive, help="zero-phase low-pass Q with this cutoff (Hz)")
        p.add_argument("--q-scalar", type=number(above=0.0, maximum=1.0), help="scalar Q in (0, 1] instead of the low-pass")
        p.add_argument("--kp", type=non_negative, help="task-space P gain")
        p.add_argument("--no-npc", action="store_true", help="switch the passivity controller off")
        p.add_argument("--no-ilc", action="store_true", help="switch learning off (every trial is trial 1)")
        p.add_argument("--integrator", choices=METHODS)
    p.set_defaults(learning_options=learning)
    p.add_argument("--ilc", choices=("fixed", "auto"),
                   help="auto: the ILC chooses its Q cut-off from the identified delay and rolls back a "
                        "growing error (default: the scenario's ilc.tuning)")
    p.add_argument("--compensator", choices=("none", "extrapolation", "ats"),
                   help="delay compensator between the numerical command and zad (default: the scenario's)")
    p.add_argument("--compensator-delay-ms", type=non_negative,
                   help="the delay it compensates (extrapolation) or starts from (ats)")


def add_coupling_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ilc-coupling", choices=("decentralised", "mimo"),
                   help="a multi-axis scenario's ILC: Eq. 1 per axis, or through the identified coupling "
                        "between the axes (default: the scenario's ilc_coupling)")


def add_motion_model_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--motion-model", choices=MOTION_MODELS,
                   help="joint-space motion model of the arms (default: the scenario's [transfer], else independent)")


def add_monitor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--monitor", metavar="HOST:PORT",
                   help="start the live browser monitor (its own process), the page at http://HOST:PORT/")
    p.add_argument("--monitor-allow-remote", action="store_true",
                   help="let --monitor bind a non-local address (actions still need the run's token)")
    p.add_argument("--monitor-linger-s", type=non_negative, default=30.0,
                   help="keep the monitor's page up this long after the run (default 30 s)")
    p.add_argument("--monitor-token-file", type=output_file, help="where to write the run's action token (mode 0600)")


def monitor_launcher(args: argparse.Namespace):
    """The :class:`~rthshil.monitor.launch.MonitorLauncher` the options ask for, or None."""
    if not args.monitor:
        return None
    from ..monitor.launch import MonitorLauncher

    return MonitorLauncher(args.monitor, args.monitor_allow_remote, args.monitor_linger_s, args.monitor_token_file)


def with_monitor(launcher, run):
    """``run()``'s summary with the monitor's beside it; the monitor closed whatever happens."""
    try:
        summary = run()
    finally:
        if launcher is not None:
            launcher.close()
    if launcher is not None:
        summary["monitor"] = launcher.summary()
    return summary


def add_touch_off_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--touch-off", action="store_true",
                   help="before the first trial, probe slowly for the specimen's contact and correct the interface's "
                        "zero (the scenario's [touch_off] limits)")


def add_cycle_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cycle-ms", type=float, default=DEFAULT_CYCLE_MS, choices=tuple(CYCLES_MS.values()),
                   help="the RSI cycle and command period: 4 (#IPO_FAST) or 12 (#IPO)")


def period_from_args(args: argparse.Namespace) -> CommandPeriod:
    """The run's command period from ``--cycle-ms`` (the one place its unit changes)."""
    return rsi_period(args.cycle_ms, "--cycle-ms")


def check_actuators(text: str) -> list[str]:
    names = [a.strip() for a in text.split(",") if a.strip()]
    for name in names:
        if name not in ACTUATORS:
            raise ConfigError(f"unknown actuator '{name}' (choose from {', '.join(ACTUATORS)})")
    return names


def options_for(name: str, args: argparse.Namespace, natural_frequency_hz: float | None = None,
                damping_ratio: float | None = None) -> dict[str, Any]:
    """The actuator options the command line sets for ``name``: an arm's motion model, the
    second-order lag's frequency and damping."""
    return actuator_options(name, args.motion_model, natural_frequency_hz, damping_ratio)


def is_arm(name: str) -> bool:
    return actuator_kind(name).arm


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The scenario of ``--scenario`` with its ``--set`` overrides."""
    return _with(load_scenario(args.scenario), parse_assignments(args.set))


def controlled_scenario(args: argparse.Namespace) -> Scenario:
    """:func:`scenario_from_args` and the controller options of :func:`add_controller_args`."""
    return _with(load_scenario(args.scenario), controller_overrides(args))


def controller_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """``--set`` and the controller options of :func:`add_controller_args` as dotted overrides."""
    overrides = parse_assignments(args.set)
    if args.learning_options:
        if args.lp is not None:
            overrides["ilc.lp"] = args.lp
        if args.fq_cut is not None:
            overrides["ilc.q"] = "lowpass"
            overrides["ilc.q_cut_hz"] = args.fq_cut
        if args.q_scalar is not None:
            overrides["ilc.q"] = "scalar"
            overrides["ilc.q_scalar"] = args.q_scalar
        if args.kp is not None:
            overrides["kp"] = args.kp
        if args.no_npc:
            overrides["npc.enabled"] = False
        if args.no_ilc:
            overrides["ilc.enabled"] = False
        if args.integrator:
            overrides["solver.integrator"] = args.integrator
    if args.ilc:
        overrides["ilc.tuning"] = args.ilc
    if args.compensator:
        overrides["compensator.kind"] = args.compensator
    if args.compensator_delay_ms is not None:
        overrides["compensator.delay_s"] = args.compensator_delay_ms * 1e-3
    return overrides


def _with(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    return apply_overrides(scenario, overrides) if overrides else scenario


def health_from_args(args: argparse.Namespace):
    """The loopback's ``--max-late-share``, ``--max-stale-share``, ``--max-late-run-ms`` as a
    :class:`~rthshil.rsi.settings.TrialHealth`."""
    from ..rsi.settings import TrialHealth

    return TrialHealth(args.max_late_share, args.max_stale_share, args.max_late_run_ms * 1e-3)


def apply_realtime(args: argparse.Namespace) -> dict[str, str] | None:
    """The loopback's ``--realtime-priority``: SCHED_FIFO for the process, before its threads start
    (they inherit it); what was applied, for the JSON, or None without the option."""
    if args.realtime_priority is None:
        return None
    from ..rsi import realtime

    return realtime.apply(args.realtime_priority)


def run_job(job, launcher, args: argparse.Namespace):
    """Run a loopback's coroutine; on a fault say it in one line, write what the run's parts
    reported to ``--json`` and return None. The monitor is closed either way."""
    import asyncio
    import sys

    from ..base.jsonfile import write_json
    from ..lab.loopback import LoopbackFault

    try:
        return asyncio.run(job)
    except LoopbackFault as exc:
        print(f"rthshil loopback: {exc}", file=sys.stderr)
        if exc.summary is not None and args.json:
            write_json(args.json, exc.summary | ({"monitor": launcher.summary()} if launcher else {}))
        return None
    finally:
        if launcher is not None:
            launcher.close()


def link_summary(out: dict) -> str:
    """The link part of a loopback's last line, from its JSON: late packets, the emulator's
    overruns, RSI timeouts, the reply p99 and the fault, if any."""
    return (f"late packets {out['late_packets']} (emulator held {out['emulator_overruns']}), "
            f"RSI timeouts {out['rsi_timeouts']}, reply p99 {out['latency'].get('p99_us')} us"
            + (f"; FAULT {out['fault']}" if out.get("fault") else ""))
