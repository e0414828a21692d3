"""What the ``rthshil`` commands share: JSON output, scenario and actuator options."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ..actuators import ACTUATORS, actuator_kind, actuator_options
from ..config import ConfigError
from ..overrides import apply_overrides, parse_assignments
from ..rsi.cycle import CYCLES_MS, DEFAULT_CYCLE_MS
from ..scenario import BUILTIN, Scenario, load_scenario
from ..transfer import MOTION_MODELS


def write_json(path: str | None, data: Any) -> None:
    """``data`` as JSON to ``path``, or to stdout for None or '-'."""
    text = json.dumps(data, indent=2)
    if path in (None, "-"):
        print(text)
        return
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"--json {path}: is a folder, not a file")
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text + "\n")


def add_scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="kist-table1",
                   help=f"built-in ({', '.join(BUILTIN)}) or a scenario TOML file (default kist-table1)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override any scenario field by its dotted name, e.g. --set npc.gd_kg_per_s=400")


def add_motion_model_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--motion-model", choices=MOTION_MODELS,
                   help="joint-space motion model of the arms (default: the scenario's [transfer], else independent)")


def add_compensator_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ilc", choices=("fixed", "auto"),
                   help="auto: the ILC chooses its Q cut-off from the identified delay and rolls back a "
                        "growing error (default: the scenario's ilc.tuning)")
    p.add_argument("--compensator", choices=("none", "extrapolation", "ats"),
                   help="delay compensator between the numerical command and zad (default: the scenario's)")
    p.add_argument("--compensator-delay-ms", type=float,
                   help="the delay it compensates (extrapolation) or starts from (ats)")


def add_monitor_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--monitor", metavar="HOST:PORT",
                   help="start the live browser monitor (its own process), the page at http://HOST:PORT/")
    p.add_argument("--monitor-allow-remote", action="store_true",
                   help="let --monitor bind a non-local address (actions still need the run's token)")
    p.add_argument("--monitor-linger-s", type=float, default=30.0,
                   help="keep the monitor's page up this long after the run (default 30 s)")
    p.add_argument("--monitor-token-file", help="where to write the run's action token (mode 0600)")


def monitor_launcher(args: argparse.Namespace):
    """The :class:`~rthshil.monitor.launch.MonitorLauncher` the options ask for, or None."""
    if not getattr(args, "monitor", None):
        return None
    from ..monitor.launch import MonitorLauncher

    return MonitorLauncher(args.monitor, args.monitor_allow_remote, args.monitor_linger_s, args.monitor_token_file)


def add_cycle_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cycle-ms", type=float, default=DEFAULT_CYCLE_MS, choices=tuple(CYCLES_MS.values()),
                   help="the RSI cycle and command period: 4 (#IPO_FAST) or 12 (#IPO)")


def check_actuators(text: str) -> list[str]:
    names = [a.strip() for a in text.split(",") if a.strip()]
    for name in names:
        if name not in ACTUATORS:
            raise ConfigError(f"unknown actuator '{name}' (choose from {', '.join(ACTUATORS)})")
    return names


def options_for(name: str, args: argparse.Namespace) -> dict[str, Any]:
    """The actuator options the command line sets for ``name``."""
    return actuator_options(name, getattr(args, "motion_model", None), getattr(args, "wn_hz", None),
                            getattr(args, "zeta", None))


def is_arm(name: str) -> bool:
    return actuator_kind(name).arm


def positive(name: str, value: float | int | None) -> None:
    if value is not None and not value > 0:
        raise ConfigError(f"{name} must be positive, got {value}")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.scenario)
    overrides = parse_assignments(getattr(args, "set", None))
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
    if getattr(args, "ilc", None):
        overrides["ilc.tuning"] = args.ilc
    if getattr(args, "compensator", None):
        overrides["compensator.kind"] = args.compensator
    if getattr(args, "compensator_delay_ms", None) is not None:
        overrides["compensator.delay_s"] = args.compensator_delay_ms * 1e-3
    if getattr(args, "integrator", None):
        overrides["solver.integrator"] = args.integrator
    return apply_overrides(scenario, overrides) if overrides else scenario
