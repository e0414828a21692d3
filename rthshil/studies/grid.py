"""The one grid runner: points run in parallel worker processes or on a Dask cluster, resumable.

``rthshil sweep``, ``compare``, ``study`` and ``virtual --sweep-delays`` all run their points
here. A *point* is a key (a short hash of its settings) and whatever the work function takes;
the work function runs one point and returns its figures (a point that fails returns its error
as figures, it does not raise).

* :func:`run_points` runs points: in this process, one after the other (``workers = 1``: any
  callable, progress in order), in worker processes (``concurrent.futures``; ``workers = 0``:
  one per CPU; the work function must be picklable, e.g. a ``functools.partial`` of a module
  function), or on a Dask cluster (``scheduler``, the ``cluster`` extra).
* :class:`Store` keeps finished points in ``points.jsonl`` (one JSON line each, appended and
  fsynced as it comes), and :func:`run_grid` skips the points found there: a grid run again
  after a crash, a Ctrl-C or a cluster that went away does only what is left.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence, TypeVar

from ..base.config import ConfigError
from ..base.jsonfile import dumps

P = TypeVar("P")
R = TypeVar("R")


class Store:
    """``points.jsonl``: one line per finished point, appended and fsynced as it comes (valid
    JSON: a figure that is not a number is ``null``, and the ``numeric`` ones are NaN again when
    read back, as they were when run)."""

    def __init__(self, folder: str | Path, numeric: Iterable[str] = ()):
        self.numeric = tuple(numeric)
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / "points.jsonl"
        self.done: dict[str, dict] = {}
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                    for name in self.numeric:
                        if name in row and row[name] is None:
                            row[name] = math.nan
                    self.done[row["key"]] = row
                except (ValueError, KeyError, TypeError):
                    continue  # a line cut short by a kill: that point runs again

    def add(self, row: dict) -> None:
        with self.path.open("a") as fh:
            fh.write(dumps(row) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.done[row["key"]] = row


def run_points(todo: Sequence[tuple[str, P]], work: Callable[[P], R], workers: int = 1,
               scheduler: str | None = None) -> Iterator[tuple[str, P, R]]:
    """``(key, point, work(point))`` for every point, as they finish (in order with one worker)."""
    if not todo:
        return
    if scheduler:
        yield from _on_cluster(todo, work, scheduler)
        return
    n = workers or (os.cpu_count() or 1)
    if n == 1:
        for key, point in todo:
            yield key, point, work(point)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=n) as pool:
        futures = {pool.submit(work, p): (k, p) for k, p in todo}
        for fut in as_completed(futures):
            key, point = futures[fut]
            yield key, point, fut.result()


def _on_cluster(todo: Sequence[tuple[str, P]], work: Callable[[P], R], scheduler: str) -> Iterable[tuple[str, P, R]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ConfigError("--scheduler needs the cluster extra: pip install 'rthshil[cluster]'") from None
    try:
        client = Client(scheduler, timeout="10s")
    except OSError as exc:
        raise ConfigError(f"--scheduler {scheduler}: no Dask scheduler answers ({exc})") from None
    try:
        futures = {client.submit(work, p, pure=False): (k, p) for k, p in todo}
        for fut in as_completed(futures):
            key, point = futures[fut]
            yield key, point, fut.result()
    finally:
        client.close()


def run_grid(keyed: Sequence[tuple[str, dict[str, Any]]], work: Callable[[dict[str, Any]], dict[str, Any]],
             store: Store, workers: int = 0, scheduler: str | None = None,
             progress: Callable[[int, int, dict], None] | None = None) -> int:
    """Run the points of ``keyed`` not yet in ``store``; each finished one is stored as
    ``{"key": ..., **point, **figures}`` at once. Returns how many ran."""
    todo = [(k, p) for k, p in keyed if k not in store.done]
    n = 0
    for key, point, figures in run_points(todo, work, workers, scheduler):
        row = {"key": key, **point, **figures}
        store.add(row)
        n += 1
        if progress:
            progress(n, len(todo), row)
    return n
