"""Listeners: what watches a server run from the housekeeping side, never from the hot path.

Like python-can's ``Notifier``/``Listener``: the server's hot path only puts one record row per
datagram into its ring (:class:`~rthshil.record.RowRing`); the runner
(:class:`~rthshil.rsi.runner.ServerRunner`) drains the ring every housekeeping tick (50 ms) and
hands the new rows to each listener, then ``on_tick``, and once a second the server's status. A listener may
take its time there (write a file, publish to a monitor) without delaying a reply; one that
raises is counted and detached, and the run goes on.
"""

from __future__ import annotations

import numpy as np


class Listener:
    """Base class: override what you need. Rows are :data:`rthshil.record.COLUMNS`."""

    def on_rows(self, rows: np.ndarray) -> None:
        """The rows recorded since the last call (a copy: keep it if you like)."""

    def on_tick(self) -> None:
        """Every housekeeping tick (50 ms), rows or not, after :meth:`on_rows`."""

    def on_second(self, status: dict) -> None:
        """Once a second: the server's summary (counters, latency, fault, the task's state)."""

    def stop(self) -> None:
        """The run is over: flush and close."""
