"""``rthshil sweep GRID.toml``: a grid of virtual campaigns, in parallel, resumable."""

from __future__ import annotations

import argparse
import sys

from ..base.cliargs import existing_file, output_file, output_folder, whole
from ..base.jsonfile import write_json


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="a grid of virtual campaigns in parallel (local processes or a Dask cluster)")
    p.add_argument("grid", type=existing_file, help="the grid TOML (scenario, trials, actuators, delays_ms, [grid] key = [values])")
    p.add_argument("--out", type=output_folder, help="output folder (default sweep-<grid name>); a second run resumes it")
    p.add_argument("--workers", type=whole, default=0, help="local worker processes (default: one per CPU)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this Dask cluster (rthshil[cluster])")
    p.add_argument("--json", type=output_file, help="summary file (default: stdout)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..studies.sweep import load_grid, run_sweep

    grid = load_grid(args.grid)
    out = args.out or f"sweep-{grid.name}"

    def progress(i, n, row):
        what = ", ".join(f"{k}={row[k]}" for k in ("actuator", "delay_ms", *grid.axes))
        result = f"ERROR {row['error']}" if row.get("error") else \
            f"e_rms_rel {row['e_rms_rel_first']:.3e} -> {row['e_rms_rel_last']:.3e}"
        print(f"[{i}/{n}] {what}: {result} ({row['wall_s']:.1f} s)", file=sys.stderr, flush=True)

    summary = run_sweep(grid, out, args.workers, args.scheduler, None if args.quiet else progress)
    write_json(args.json, summary)
    print(f"sweep {grid.name}: {summary['points']} points ({summary['run']} run, {summary['skipped_done']} already "
          f"done), {summary['errors']} with errors -> {summary['csv']}", file=sys.stderr)
    return 1 if summary["errors"] else 0
