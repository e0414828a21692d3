"""``rthshil study kuka-experiment``: the ablation over the paper's suspects, and its loopback check."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..base.cliargs import count, output_file, output_folder, whole
from ..base.jsonfile import write_json


def add_parser(sub) -> None:
    p = sub.add_parser("study", help="studies: kuka-experiment (why ILC did not converge on the KR16)")
    p.add_argument("study", choices=("kuka-experiment",))
    p.add_argument("--trials", type=count, default=25)
    p.add_argument("--seeds", type=count, default=3, help="noise seeds per configuration (at least 3 for the table)")
    p.add_argument("--workers", type=whole, default=0, help="worker processes (default: one per CPU)")
    p.add_argument("--out", type=output_folder, default="study-kuka-experiment", help="output folder; a second run resumes it")
    p.add_argument("--loopback-trials", type=whole, default=25,
                   help="trials of the full loopback that confirms baseline and best (0: none)")
    p.add_argument("--only", help="comma list of configuration names (default: all)")
    p.add_argument("--json", type=output_file, help="the study's JSON also here ('-' for stdout)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..base.config import ConfigError
    from ..studies.study import CONFIGS, run_study, write_outputs
    configs = CONFIGS
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = sorted(set(names) - {c.name for c in CONFIGS})
        if unknown:
            raise ConfigError(f"--only: unknown configuration(s) {', '.join(unknown)} "
                              f"(choose from {', '.join(c.name for c in CONFIGS)})")
        configs = tuple(c for c in CONFIGS if c.name in names)

    def progress(i, n, row):
        what = ", ".join(f"{k}={v}" for k, v in row.items() if "." in k)
        res = f"ERROR {row['error']}" if row.get("error") else \
            f"e_rms_rel {row['e_rms_rel_first']:.2e} -> {row['e_rms_rel_last']:.2e}"
        print(f"[{i}/{n}] {what or 'baseline'}: {res} ({row['wall_s']:.1f} s)", file=sys.stderr, flush=True)

    out = Path(args.out)
    study = run_study(out, args.trials, args.seeds, args.workers, configs, None if args.quiet else progress)
    if not args.only or "baseline" in args.only.split(","):
        from ..studies.study import symptoms

        study["symptoms"] = symptoms(args.trials)  # what the paper saw, measured on the baseline
    if args.loopback_trials:
        from ..lab.confirm import confirm_in_loopback

        study["loopback"] = confirm_in_loopback(configs, args.loopback_trials, out, args.quiet)
    study["files"] = write_outputs(study, out)
    if args.json:
        write_json(args.json, study)
    for r in study["rows"]:
        print(f"{r['name']:>30}: {r['e_rms_rel_first']:.2e} -> {r['e_rms_rel_last']:.2e} ({r['ratio']:.2f}x), "
              f"NPC {r['npc_max_force_n']:.1f} N, contact {r['contact_onset_error_ms']:+.1f} ms", file=sys.stderr)
    errors = sum(len(r["errors"]) for r in study["rows"]) + sum(1 for x in study.get("loopback", []) if x.get("fault"))
    print(f"study kuka-experiment -> {study['files']['markdown']}", file=sys.stderr)
    return 1 if errors else 0
