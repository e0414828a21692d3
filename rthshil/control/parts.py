"""Work in parts: a generator that yields between parts and returns its result (pure).

A trial's closing (learning from it axis by axis, then its result) is such a generator, so that
the server can run one part after each reply instead of all of it before the robot's next
datagram (:meth:`~rthshil.control.trials.TrialDriver.finish_part`); anything else runs it to the
end at once (:func:`run_parts`).
"""

from __future__ import annotations

from typing import Callable, Generator, TypeVar

R = TypeVar("R")


def run_parts(parts: Generator[None, None, R]) -> R:
    """Every part at once; the generator's result."""
    while True:
        try:
            next(parts)
        except StopIteration as done:
            return done.value


def at_once(work: Callable[[], R]) -> Callable[[], Generator[None, None, R]]:
    """``work`` as work of one part (nothing in it worth splitting)."""
    def parts() -> Generator[None, None, R]:
        yield from ()
        return work()
    return parts
