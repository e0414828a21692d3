"""The per-cycle record: one CSV format for the server, the loopback and the virtual experiment.

Columns (SI units; one row per command cycle):

=============== ===================================================================================
``ipoc``        the robot's IPOC of the datagram (server); the campaign's cycle number (virtual)
``t_s``         robot time since the session started (server); simulated time (virtual)
``phase``       0 settle, 1 trial, 2 return, 3 done (:data:`rthshil.trials.PHASE_CODES`)
``trial``       trial number, from 1 (0 before the first)
``k``           cycle within the trial, from 0; -1 outside a trial
``z_m``         numerical interface displacement z at the command instant t_k
``zad_m``       the command zad sent for cycle k (after the bound)
``z_meas_m``    the measured interface position z'meas at cycle k
``f_meas_n``    F' of the newest 1 ms step the command of cycle k was computed with (the step
                ending at t_k); at k = 0 the force the loop starts from, m_exp g
``f_damping_n`` Fd (Eq. 2) of that step; 0 at k = 0
``latency_us``  the server's reply latency (arrival to ``sendto``); NaN in a virtual run
``flags``       bits: 1 correction clipped, 2 Stop sent, 4 IPOC gap before, 8 stale IPOC,
                16 an operator's action took effect (monitor: stop, abort, hold, release),
                32 held before the next trial by the operator
=============== ===================================================================================

Outside a trial the physics columns are NaN. Rows of a trial mean the same in a server record
and in ``rthshil virtual --record``: both come from :meth:`rthshil.hybrid.TrialRecord.row`.

:class:`RecordWriter` appends rows to the file and ``fsync``s on :meth:`~RecordWriter.sync`:
a killed process leaves a readable file up to its last sync.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .hybrid import TrialRecord

COLUMNS = ("ipoc", "t_s", "phase", "trial", "k", "z_m", "zad_m", "z_meas_m", "f_meas_n", "f_damping_n",
           "latency_us", "flags")
FORMATS = ["%d", "%.6f", "%d", "%d", "%d", "%.9g", "%.9g", "%.9g", "%.6g", "%.6g", "%.1f", "%d"]
COL = {name: i for i, name in enumerate(COLUMNS)}

# flags bits
FLAG_CLIPPED = 1  # correction bounded before sending
FLAG_STOP = 2  # Stop sent
FLAG_GAP = 4  # IPOC gap before this datagram
FLAG_STALE = 8  # duplicate or old IPOC
FLAG_OPERATOR = 16  # an operator's action (stop, abort, hold, release) took effect at this row
FLAG_HELD = 32  # the operator holds the campaign before its next trial

TRIAL_PHASE = 1


def trial_rows(rec: TrialRecord, trial: int, t0_s: float = 0.0, ipoc0: int = 0) -> np.ndarray:
    """The rows of one virtual trial: cycle numbers as ``ipoc``, no latency, no flags."""
    n = rec.cycles_done
    rows = np.full((n, len(COLUMNS)), np.nan)
    for k in range(n):
        t, z, zad, zm, f, fd = rec.row(k)
        rows[k] = (ipoc0 + k, t0_s + t, TRIAL_PHASE, trial, k, z, zad, zm, f, fd, np.nan, 0)
    return rows


class RecordWriter:
    """A record CSV being written: header at once, rows as they come, fsync on :meth:`sync`."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("w", buffering=1 << 16)
        self._fh.write(",".join(COLUMNS) + "\n")
        self.sync()

    def write(self, rows: np.ndarray) -> None:
        if len(rows):
            np.savetxt(self._fh, rows, delimiter=",", fmt=FORMATS)

    def sync(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self.sync()
            self._fh.close()


def read_record(path: str | Path) -> np.ndarray:
    """A record CSV as an array (columns as :data:`COLUMNS`)."""
    return np.atleast_2d(np.loadtxt(path, delimiter=",", skiprows=1))


class RowRing:
    """A preallocated ring of record rows: the hot path puts, housekeeping drains.

    :meth:`put` stores one row (a tuple of ``len(COLUMNS)`` numbers) and never allocates;
    :meth:`drain` returns a copy of the rows put since the last drain. Rows overwritten before
    they were drained are counted in :attr:`overruns`, never silently lost.
    """

    def __init__(self, capacity: int = 8192, columns: int = len(COLUMNS)):
        self._rows = np.full((capacity, columns), np.nan)
        self._cap = capacity
        self._n = 0
        self._drained = 0
        self.overruns = 0

    def put(self, row: tuple) -> None:
        self._rows[self._n % self._cap] = row
        self._n += 1

    def __len__(self) -> int:
        """Rows put so far."""
        return self._n

    def drain(self) -> np.ndarray:
        start = max(self._drained, self._n - self._cap)
        self.overruns += start - self._drained
        idx = np.arange(start, self._n) % self._cap
        self._drained = self._n
        return self._rows[idx]
