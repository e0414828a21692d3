"""``rthshil reference``, ``accuracy`` and ``scenario``: the benchmark system itself."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..base.cliargs import number, output_file
from ..base.config import to_mapping
from ..base.jsonfile import write_json
from ..model.overrides import dump_toml
from .common import add_scenario_args, scenario_from_args


def add_parser(sub) -> None:
    p = sub.add_parser("reference", help="monolithic reference solution of a scenario")
    add_scenario_args(p)
    p.add_argument("--csv", type=output_file, help="write t,z,zdot,y,F at the integrator rate")
    p.add_argument("--json", type=output_file, help="write the check values (default: stdout)")
    p.add_argument("--method", default="Radau", choices=("Radau", "BDF", "LSODA", "DOP853"))
    p.add_argument("--rtol", type=number(above=0.0, below=1.0), default=1e-10)
    p.set_defaults(func=reference)

    p = sub.add_parser("accuracy", help="integrator and specimen sub-step accuracy study")
    add_scenario_args(p)
    p.add_argument("--json", type=output_file, help="result file (default: stdout)")
    p.set_defaults(func=accuracy)

    p = sub.add_parser("scenario", help="print a scenario as TOML (a starting point for your own)")
    add_scenario_args(p)
    p.set_defaults(func=scenario)


def reference(args: argparse.Namespace) -> int:
    from ..model.reference import reference_solution

    sc = scenario_from_args(args)
    ref = reference_solution(sc, method=args.method, rtol=args.rtol)
    if args.csv:
        Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
        ref.to_csv(args.csv)
    write_json(args.json, {"scenario": sc.name, "method": args.method, "rtol": args.rtol, **ref.summary()})
    return 0


def accuracy(args: argparse.Namespace) -> int:
    from ..studies.accuracy import accuracy_report

    write_json(args.json, accuracy_report(scenario_from_args(args)))
    return 0


def scenario(args: argparse.Namespace) -> int:
    """The scenario as TOML: a one-axis or a multi-axis one (``kist-table1-3d``, ``marths-*``)."""
    from ..model.multiscenario import is_multi_axis, load_multi_axis_scenario
    from ..model.overrides import apply_overrides, parse_assignments

    if is_multi_axis(args.scenario):
        sc = load_multi_axis_scenario(args.scenario)
        overrides = parse_assignments(args.set)
        print(dump_toml(to_mapping(apply_overrides(sc, overrides) if overrides else sc)), end="")
        return 0
    print(dump_toml(to_mapping(scenario_from_args(args))), end="")
    return 0
