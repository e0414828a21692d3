"""``rthshil doctor``: do the cell's files agree, and is this host ready?"""

from __future__ import annotations

import argparse

from ..base.cliargs import existing_file


def add_parser(sub) -> None:
    p = sub.add_parser("doctor", help="check that the cell's TOML, Ethernet XML, signal flow and KRL agree; and the host")
    p.add_argument("--config", type=existing_file, required=True, help="the cell's TOML, e.g. deploy/rthshil.toml")
    p.add_argument("--offline", action="store_true", help="check the files only, not this host")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..rsi.doctor import run_doctor

    d = run_doctor(args.config, args.offline)
    for f in d.findings:
        if f.ok:
            print(f"  ok       {f.what}")
        else:
            print(f"  PROBLEM  {f.what}\n           fix: {f.fix}")
    n = len(d.problems)
    print(f"{'no problems' if n == 0 else f'{n} problem(s)'}"
          f"{' (host not checked: --offline)' if args.offline else ''}")
    return 1 if n else 0
