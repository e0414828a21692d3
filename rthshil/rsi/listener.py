"""Listeners: what watches a server run from the housekeeping side, never from the hot path.

Like python-can's ``Notifier``/``Listener``: the server's hot path only puts one record row per
datagram into its ring (:class:`~rthshil.control.record.RowRing`); the runner
(:class:`~rthshil.rsi.runner.ServerRunner`) drains the ring every housekeeping tick (50 ms) and
hands the new rows to each listener, then ``on_tick``, and once a second the server's status. A
listener may take its time there (write a file, publish to a monitor) without delaying a reply;
one that raises is counted and detached, and the run goes on.

:class:`Listener` is a protocol with do-nothing defaults: subclass it and override what you need,
or give any object these four methods. The record writer is one
(:class:`~rthshil.control.record.RecordWriter`: rows appended as they come, ``fsync`` once a
second, closed at the end; exported here as ``Recorder``).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..control.record import RecordWriter as Recorder  # the record CSV, written as a listener

__all__ = ["Listener", "Recorder"]


class Listener(Protocol):
    """What the runner calls. Rows are :data:`rthshil.control.record.COLUMNS`."""

    def on_rows(self, rows: np.ndarray) -> None:
        """The rows recorded since the last call (a copy: keep it if you like)."""

    def on_tick(self) -> None:
        """Every housekeeping tick (50 ms), rows or not, after :meth:`on_rows`."""

    def on_second(self, status: dict) -> None:
        """Once a second: the server's summary (counters, latency, fault, the task's state)."""

    def stop(self) -> None:
        """The run is over: flush and close."""
