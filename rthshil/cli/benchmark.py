"""``rthshil benchmark vrths`` (the field's RTHS benchmark control problem, J1-J9) and ``rthshil
benchmark marths`` (its multi-axial one on the robot, J1-J10 per axis)."""

from __future__ import annotations

import argparse
import sys

from ..base.cliargs import count as positive_int
from ..base.cliargs import output_file, output_folder, positive, whole


def _list(text: str, kind=str) -> tuple:
    return tuple(kind(x.strip()) for x in text.split(",") if x.strip())


def add_parser(sub) -> None:
    p = sub.add_parser("benchmark", help="the field's benchmark problems (vrths: the RTHS benchmark control problem; "
                                                 "marths: its multi-axial one on the robot)")
    bsub = p.add_subparsers(dest="benchmark", required=True)
    v = bsub.add_parser("vrths", help="the RTHS benchmark control problem (Silva et al. 2020): J1-J9 over cases, "
                                      "records, perturbed plants and controllers")
    v.add_argument("--case", default="1,2,3,4", help="comma list of 1..4")
    v.add_argument("--record", default="elcentro,kobe,morganhill",
                   help="comma list of built-in records or record files (two columns: t_s, acc_m_s2)")
    v.add_argument("--plants", type=whole, default=20, help="perturbed plants beside the nominal one (0: nominal only)")
    v.add_argument("--seed", type=whole, default=0)
    v.add_argument("--controller", default="all", help="all, or a comma list of sample, extrapolation, ats, feedforward")
    v.add_argument("--intensity", type=positive, default=0.4, help="scale of the records")
    v.add_argument("--integrator", default="rk4", help="rk4, ode3, ode8, exact, cr, kr-alpha")
    v.add_argument("--workers", type=whole, default=0, help="worker processes (0: one per CPU)")
    v.add_argument("--out", type=output_folder, required=True, help="output folder; a second run resumes it")
    v.add_argument("--json", type=output_file, help="the summary also here ('-' for stdout)")
    v.add_argument("--no-figure", action="store_true")
    v.add_argument("--quiet", action="store_true")
    v.set_defaults(func=run_vrths)
    m = bsub.add_parser("marths", help="the multi-axial RTHS benchmark (Condori Uribe et al. 2023) on the robot: "
                                       "the frame's joint in x and its rotation, J1-J10 per axis")
    m.add_argument("--record", default="elcentro,kobe,morganhill",
                   help="comma list of built-in records or record files (two columns: t_s, acc_m_s2)")
    m.add_argument("--controller", default="all",
                   help="all, or a comma list of none, extrapolation, ats, ilc, mimo, ats+ilc")
    m.add_argument("--plants", type=whole, default=0,
                   help="perturbed plants (delays within +-25 %% of the loopback's) beside the nominal one")
    m.add_argument("--seed", type=whole, default=0)
    m.add_argument("--intensity", type=positive, default=0.4, help="scale of the records")
    m.add_argument("--trials", type=positive_int, default=5, help="trials of a learning controller (the last scored)")
    m.add_argument("--actuator", default="kr16", help="the robot model: kr16 (default), irb120, or a 1-D model")
    m.add_argument("--duration-s", type=positive, help="only the record's first seconds")
    m.add_argument("--workers", type=whole, default=0, help="worker processes (0: one per CPU)")
    m.add_argument("--out", type=output_folder, required=True, help="output folder; a second run resumes it")
    m.add_argument("--json", type=output_file, help="the summary also here ('-' for stdout)")
    m.add_argument("--quiet", action="store_true")
    m.set_defaults(func=run_marths)


def run_vrths(args: argparse.Namespace) -> int:
    from ..base.config import ConfigError
    from ..base.jsonfile import write_json
    from ..model.frame3 import frame
    from ..model.groundmotion import load_ground_motion
    from ..studies.benchmark_vrths import run_benchmark, write_outputs
    from ..studies.vrths import CONTROLLERS, check_intensity

    try:
        cases = _list(args.case, int)
    except ValueError:
        raise ConfigError(f"--case: a comma list of 1..4, got {args.case!r}") from None
    for c in cases:
        frame(c)  # an unknown case stops here
    records = _list(args.record)
    if not cases or not records:
        raise ConfigError("--case and --record need at least one each")
    for r in records:
        load_ground_motion(r)  # a missing or malformed record file stops here
    controllers = CONTROLLERS if args.controller == "all" else _list(args.controller)
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad or not controllers:
        raise ConfigError(f"--controller: unknown {', '.join(bad) or '(none)'} (choose from all, {', '.join(CONTROLLERS)})")
    check_intensity(cases, records, args.intensity)

    def progress(i, n, row):
        if not args.quiet:
            runs = row.get("runs") or []
            nominal = next((r for r in runs if r["plant"] == "nominal"), None)
            j = nominal["J"] if nominal else None
            what = f"ERROR {row['error']}" if row.get("error") else (
                f"nominal J1 {j[0]} ms, J2 {j[1]:.2f} %, J4 {j[3]:.2f} %" if j and j[1] is not None else "diverged")
            print(f"[{i}/{n}] case {row['case']} {row['record']} {row['controller']}: {what} "
                  f"({row.get('lanes', 0)} plants, {row.get('wall_s', 0):.1f} s)", file=sys.stderr, flush=True)

    result = run_benchmark(args.out, cases, records, controllers, args.plants, args.seed, args.intensity,
                           args.integrator, args.workers, progress)
    files = write_outputs(result, args.out, figure=not args.no_figure)
    if args.json:
        write_json(args.json, {k: v for k, v in result.items() if k != "runs"}, indent=1)
    if not args.quiet:
        print(f"vrths: {len(result['runs'])} runs, {result['compute_s']:.0f} s of compute, "
              f"{result['us_per_lane_step'] or 0:.1f} us per plant-step -> {files['json']}", file=sys.stderr)
    bad_runs = [r for r in result["runs"] if r["diverged"]]
    return 1 if result["errors"] or bad_runs else 0


def run_marths(args: argparse.Namespace) -> int:
    from ..base.config import ConfigError
    from ..base.jsonfile import write_json
    from ..model.groundmotion import load_ground_motion
    from ..studies.benchmark_marths import CONTROLLERS, run_benchmark, write_outputs
    from ..transfer.registry import ACTUATORS

    records = _list(args.record)
    if not records:
        raise ConfigError("--record needs at least one record")
    for r in records:
        load_ground_motion(r)
    controllers = CONTROLLERS if args.controller == "all" else _list(args.controller)
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad or not controllers:
        raise ConfigError(f"--controller: unknown {', '.join(bad) or '(none)'} (choose from all, {', '.join(CONTROLLERS)})")
    if args.actuator not in ACTUATORS:
        raise ConfigError(f"--actuator {args.actuator}: not one of {', '.join(ACTUATORS)}")

    def progress(i, n, row):
        if not args.quiet:
            r = (row.get("runs") or [{}])[0]
            j = r.get("J") or {}
            what = (f"ERROR {row['error']}" if row.get("error") else "diverged" if r.get("diverged") else
                    "J2 x {:.2f} %, theta {:.2f} %".format(j["x"][1], j["theta"][1]))
            print(f"[{i}/{n}] {row['record']} {row['controller']} plant {row['plant']}: {what} "
                  f"({row.get('wall_s', 0):.1f} s)", file=sys.stderr, flush=True)

    result = run_benchmark(args.out, records, controllers, args.plants, args.seed, args.intensity, args.trials,
                           args.actuator, args.duration_s, args.workers, progress)
    files = write_outputs(result, args.out)
    if args.json:
        write_json(args.json, {k: v for k, v in result.items() if k != "runs"}, indent=1)
    if not args.quiet:
        print(f"marths: {len(result['runs'])} runs, {result['compute_s']:.0f} s of compute -> {files['json']}",
              file=sys.stderr)
    return 1 if result["errors"] or any(r["diverged"] for r in result["runs"]) else 0
