"""Command-line arguments checked as they are parsed: a mistake is one line and exit code 2.

:class:`Parser` is an ``argparse.ArgumentParser`` whose errors are one line
(``rthshil virtual: error: argument --trials: must be at least 1, got 0``) with exit code 2,
for itself and every subcommand. The types below check a value where it is read, so a zero, a
negative number, NaN, a missing file or a folder given for a file never reaches the code that
uses it:

* :func:`number`: a finite number, optionally bounded (``positive``, ``non_negative``,
  ``probability``, whole numbers with ``kind=int``);
* :func:`existing_file`: a file that is there (not a folder).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Callable, NoReturn


class Parser(argparse.ArgumentParser):
    """One line for every mistake: ``PROG: error: MESSAGE`` on stderr, exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def number(kind: type = float, minimum: float | None = None, maximum: float | None = None, above: float | None = None,
           below: float | None = None) -> Callable[[str], float]:
    """An argparse type: ``kind`` (float or int) within the bounds, never NaN or infinite."""

    def parse(text: str):
        try:
            value = int(text, 0) if kind is int else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {'a whole number' if kind is int else 'a number'}: {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum:g}, got {text}")
        if above is not None and not value > above:
            raise argparse.ArgumentTypeError(f"must be above {above:g}, got {text}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"must be at most {maximum:g}, got {text}")
        if below is not None and not value < below:
            raise argparse.ArgumentTypeError(f"must be below {below:g}, got {text}")
        return value

    return parse


positive = number(above=0.0)
non_negative = number(minimum=0.0)
probability = number(minimum=0.0, below=1.0)
count = number(int, minimum=1)  # trials, seeds, repeats: one or more
whole = number(int, minimum=0)  # zero or more


def existing_file(text: str) -> str:
    """An argparse type: a file that exists (a folder or nothing there is a mistake)."""
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, not a file")
    if not p.exists():
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    return text


def output_file(text: str) -> str:
    """An argparse type: where a file will be written (``-`` for stdout): not a folder, and not
    inside a file. Checked before the run, so a long run never ends unable to write its result."""
    if text == "-":
        return text
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, not a file")
    if any(parent.exists() and not parent.is_dir() for parent in p.parents):
        raise argparse.ArgumentTypeError(f"{text}: a part of the path is a file, not a folder")
    return text


def output_folder(text: str) -> str:
    """An argparse type: a folder to write into (made if need be), not a file."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    if any(parent.exists() and not parent.is_dir() for parent in p.parents):
        raise argparse.ArgumentTypeError(f"{text}: a part of the path is a file, not a folder")
    return text
