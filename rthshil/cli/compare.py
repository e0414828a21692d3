"""``rthshil compare``: every delay compensator over delays, actuators and links, one table and figure."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..base.cliargs import count, output_file, output_folder, whole
from ..base.jsonfile import write_json
from .common import add_scenario_args


def _list(text: str, kind=str) -> tuple:
    return tuple(kind(x.strip()) for x in text.split(",") if x.strip())


def add_parser(sub) -> None:
    p = sub.add_parser("compare", help="compare the delay compensators (and ILC) over delays, actuators, links")
    add_scenario_args(p)
    p.add_argument("--trials", type=count, default=20)
    p.add_argument("--methods", help="comma list (default all: ilc, ilc-auto, extrapolation+ilc, ats+ilc, "
                                     "ats+ilc-auto)")
    p.add_argument("--actuators", default="second-order,stewart,kr16")
    p.add_argument("--delays-ms", default="10,20,30,40,50,60,70,80,90,100", help="tau, each side")
    p.add_argument("--links", default="ideal,jitter,loss",
                   help="ideal, jitter (the KR C4 model's varying delay) and/or loss (2 %% of the datagrams each way)")
    p.add_argument("--workers", type=whole, default=0)
    p.add_argument("--out", type=output_folder, default="compare", help="output folder; a second run resumes it")
    p.add_argument("--json", type=output_file, help="the table's JSON also here ('-' for stdout)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..base.config import ConfigError
    from ..model.scenario import load_scenario
    from ..studies.compare import LINKS, METHODS, run_compare, write_outputs
    from ..transfer.registry import ACTUATORS
    if args.set:
        raise ConfigError("compare runs a scenario as it is: write a scenario file instead of --set")
    load_scenario(args.scenario)  # a typo stops here
    methods = _list(args.methods) if args.methods else tuple(METHODS)
    actuators = _list(args.actuators)
    links = _list(args.links)
    try:
        delays = _list(args.delays_ms, float)
    except ValueError:
        raise ConfigError(f"--delays-ms: not a comma list of numbers: {args.delays_ms}") from None
    for what, given, known in (("method", methods, METHODS), ("actuator", actuators, ACTUATORS),
                               ("link", links, LINKS)):
        bad = [x for x in given if x not in known]
        if bad or not given:
            raise ConfigError(f"unknown {what}(s) {', '.join(bad) or '(none given)'} (choose from {', '.join(known)})")
    if any(not (d >= 0) for d in delays) or not delays:
        raise ConfigError("--delays-ms must be zero or more")

    def progress(i, n, row):
        res = f"ERROR {row['error']}" if row.get("error") else \
            f"{row['e_rms_rel_first']:.2e} -> {row['e_rms_rel_last']:.2e}"
        print(f"[{i}/{n}] {row['actuator']} {row['delay_ms']:g} ms {row['compensator.kind']} "
              f"{row['ilc.tuning']}: {res} ({row['wall_s']:.1f} s)", file=sys.stderr, flush=True)

    result = run_compare(Path(args.out), args.scenario, args.trials, methods, actuators, delays, links,
                         args.workers, None if args.quiet else progress)
    result["files"] = write_outputs(result, Path(args.out))
    if args.json:
        write_json(args.json, result)
    errors = sum(1 for r in result["rows"] if r["error"])
    print(f"compare: {len(result['rows'])} campaigns, {errors} with errors -> {result['files']['markdown']}",
          file=sys.stderr)
    return 1 if errors else 0
