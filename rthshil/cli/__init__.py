"""The ``rthshil`` command line, one module per command.

reference, accuracy, scenario (:mod:`.scenario`), model, virtual, sweep, study, compare, benchmark, loopback, serve, monitor, doctor, bench,
nonlinearity, site. Each module has ``add_parser(sub)``; the function it sets runs the command.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from typing import Sequence

from ..base.cliargs import Parser
from ..base.config import ConfigError
from . import (
    bench,
    benchmark,
    compare,
    doctor,
    loopback,
    model,
    monitor,
    nonlinearity,
    scenario,
    serve,
    site,
    study,
    sweep,
    virtual,
)

COMMANDS = (scenario, model, virtual, sweep, study, compare, benchmark, nonlinearity, loopback, doctor, serve, site, monitor, bench)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="rthshil", description="Real-time hybrid substructuring with robot arms.")
    parser.add_argument("-v", "--verbose", action="store_true")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run a command; a mistake on the command line or in a setting is one line and exit code 2,
    a fault of the run exit code 1."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a mistake (one line printed, code 2) or --help (code 0)
        return int(exc.code or 0)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s", force=True)
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"rthshil: configuration error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rthshil: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the output went to a pipe that closed (| head): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
