"""Per-cycle recording of a server run, crash-safe to the last second.

The hot path only stores numbers into a preallocated ring of rows (:meth:`Recorder.record`).
Once a second the server's housekeeping calls :meth:`Recorder.flush`, which appends the new
rows to the CSV file and ``fsync``s it: a killed server leaves a readable file up to its last
flush. Columns: ``ipoc, t_s, z_m, zad_m, z_meas_m, f_meas_n, f_damping_n, latency_us, flags``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

COLUMNS = ("ipoc", "t_s", "z_m", "zad_m", "z_meas_m", "f_meas_n", "f_damping_n", "latency_us", "flags")

# flags bits
FLAG_CLIPPED = 1  # correction bounded before sending
FLAG_STOP = 2  # Stop sent
FLAG_GAP = 4  # IPOC gap before this datagram
FLAG_STALE = 8  # duplicate or old IPOC


class Recorder:
    def __init__(self, path: str | Path, capacity: int = 8192):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._rows = np.full((capacity, len(COLUMNS)), np.nan)
        self._cap = capacity
        self._n = 0  # rows recorded
        self._flushed = 0
        self.overruns = 0  # rows lost because a flush came too late
        self._fh = self.path.open("w", buffering=1 << 16)
        self._fh.write(",".join(COLUMNS) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def record(self, ipoc: int, t: float, z: float, zad: float, z_meas: float, f: float, fd: float,
               latency_us: float, flags: int) -> None:
        row = self._rows[self._n % self._cap]
        row[0] = ipoc
        row[1] = t
        row[2] = z
        row[3] = zad
        row[4] = z_meas
        row[5] = f
        row[6] = fd
        row[7] = latency_us
        row[8] = flags
        self._n += 1

    def flush(self) -> int:
        """Write the rows recorded since the last flush; returns how many."""
        start = max(self._flushed, self._n - self._cap)
        self.overruns += start - self._flushed
        idx = np.arange(start, self._n) % self._cap
        if len(idx):
            np.savetxt(self._fh, self._rows[idx], delimiter=",",
                       fmt=["%d", "%.6f", "%.9g", "%.9g", "%.9g", "%.6g", "%.6g", "%.1f", "%d"])
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._flushed = self._n
        return len(idx)

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._fh.close()
