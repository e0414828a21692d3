"""``rthshil nonlinearity``: nonlinearity from the gradients of a fitted network."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..base.cliargs import count, existing_file, non_negative, output_file, output_folder, whole
from ..base.config import ConfigError
from ..base.jsonfile import write_json


def add_parser(sub) -> None:
    p = sub.add_parser("nonlinearity", help="nonlinearity from the gradients of a fitted network")
    p.add_argument("file", nargs="?", type=existing_file, help="a CSV file or a recorded RTHS run")
    p.add_argument("--demo", choices=("lanl-frame",), help="the simulated Los Alamos frame, every state")
    p.add_argument("--signal", help="the column to predict one step ahead")
    p.add_argument("--input", help="an exogenous input column (optional)")
    p.add_argument("--specimen", action="store_true",
                   help="a server record: the specimen's force from its motion (f_meas_n from z_meas_m, --signal-lags 0)")
    p.add_argument("--lags", type=count, default=8)
    p.add_argument("--signal-lags", type=whole, help="lags of the signal itself (default: --lags; 0: from the input alone)")
    p.add_argument("--stride", type=count, default=1, help="samples between lags (default 1)")
    p.add_argument("--seeds", type=count, default=3, help="networks trained from this many seeds")
    p.add_argument("--l2", type=non_negative, default=1e-3, help="weight decay of the networks")
    p.add_argument("--reference", type=existing_file, help="a baseline CSV for the AR(5) residual test")
    p.add_argument("--json", type=output_file, help="result file (default: stdout)")
    p.add_argument("--plots", type=output_folder, help="folder for gradient histograms (PNG)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..analysis.nonlinearity import Settings, histograms

    seeds = tuple(range(args.seeds))
    if args.demo:
        from ..analysis.demo import lanl_frame

        out = lanl_frame(Settings(lags=args.lags, stride=args.stride, seeds=seeds, l2=args.l2), Path(args.plots) if args.plots else None,
                         progress=lambda line: print(line, file=sys.stderr, flush=True))
        write_json(args.json, out)
        g = out["summary"]["grad_std"]
        print(f"linear max {g['linear_max']:.4f} < bumper min {g['bumper_min']:.4f}: {g['separates']}; "
              f"Spearman(gap, grad_std) {g['spearman_gap_vs_score']:.3f}; "
              f"{out['score_seconds_per_record']:.1f} s per record", file=sys.stderr)
        return 0
    if args.specimen:  # the restoring-force form on a server record: force from motion
        args.signal = args.signal or "f_meas_n"
        args.input = args.input or "z_meas_m"
        args.signal_lags = 0 if args.signal_lags is None else args.signal_lags
    if not args.file or not args.signal:
        raise ConfigError("give FILE --signal COLUMN, FILE --specimen, or --demo lanl-frame")
    from ..analysis.records import score_csv

    settings = Settings(lags=args.lags, stride=args.stride, seeds=seeds, signal_lags=args.signal_lags, l2=args.l2)
    out, sc = score_csv(args.file, args.signal, args.input, settings, args.reference)
    if "warning" in out:
        print(f"warning: {out['warning']}", file=sys.stderr)
    if args.plots:
        Path(args.plots).mkdir(parents=True, exist_ok=True)
        histograms(sc, Path(args.plots) / f"gradients_{Path(args.file).stem}.png", Path(args.file).name)
    write_json(args.json, out)
    print(f"{args.file}: grad_std {sc.grad_std:.4f}, pooled over seeds {sc.grad_std_pooled:.4f}; held-out NMSE "
          f"network {sc.validation_nmse:.2g}, linear {sc.linear_nmse:.2g} ({out['samples']} samples)", file=sys.stderr)
    return 0
