"""What a trial recorded: :class:`TrialRecord` (its arrays), and the per-cycle record, one CSV
format for the server, the loopback and the virtual experiment.

Columns (SI units; one row per command cycle):

=============== ===================================================================================
``ipoc``        the robot's IPOC of the datagram (server); the campaign's cycle number (virtual)
``t_s``         robot time since the session started (server); simulated time (virtual)
``phase``       0 settle, 1 trial, 2 return, 3 done, 4 touch-off (:data:`rthshil.control.trials.PHASE_CODES`)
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
                32 held before the next trial by the operator, 64 a cycle the PC did not see
                (its datagram lost: ``zad_m`` and ``z_meas_m`` NaN; a virtual record's row)
=============== ===================================================================================

Outside a trial the physics columns are NaN; a touch-off row has its command (``zad_m``), the
measured position (``z_meas_m``) and the newest force sample (``f_meas_n``). A trial's rows are
in the model's frame: after a touch-off the robot runs ``offset_m`` (the JSON's ``touch_off``)
from them. Rows of a trial mean the same in a server record
and in ``rthshil virtual --record``: both come from :meth:`TrialRecord.row`.

:class:`RecordWriter` appends rows to the file and ``fsync``s on :meth:`~RecordWriter.sync`:
a killed process leaves a readable file up to its last sync.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class TrialRecord:
    """Everything one trial produced (SI units). Step arrays at 1 kHz, cycle arrays at 250 Hz."""

    t_step: np.ndarray  # start time of each integrator step
    z: np.ndarray  # interface displacement at the step's start
    zdot: np.ndarray
    force_meas: np.ndarray  # F'
    force_damping: np.ndarray  # Fd
    force_ad: np.ndarray  # F'ad = F' + Fd
    zdot_meas_held: np.ndarray  # z'dot_meas as the NPC saw it
    t_cycle: np.ndarray
    z_cycle: np.ndarray  # z at each command instant
    z_meas: np.ndarray  # z'meas (NaN at a cycle the PC did not see)
    e_track: np.ndarray  # z - z'meas (NaN at a cycle the PC did not see)
    z_command: np.ndarray  # zad as sent, after the bound (NaN at a cycle the PC did not see)
    delta_ilc: np.ndarray  # dILC used in this trial
    seen: np.ndarray  # bool per cycle: the PC had the robot's datagram of it (False: lost, caught up after)
    force_start: float = float("nan")  # F' the loop starts from (the static force m_exp g)
    every: int = 4  # integrator steps per command period
    cycles_done: int = 0
    steps_done: int = 0
    command_clipped: int = 0
    faults: int = 0

    @property
    def missed(self) -> int:
        """Cycles of the trial so far the PC did not see (their datagram lost or late)."""
        c = self.cycles_done
        return int(c - np.count_nonzero(self.seen[:c]))

    def seen_cycles(self) -> slice | np.ndarray:
        """The cycles done that the PC saw, as an index (a plain slice when it saw them all)."""
        c = self.cycles_done
        return slice(0, c) if self.missed == 0 else np.flatnonzero(self.seen[:c])

    def filled(self, values: np.ndarray) -> np.ndarray:
        """A cycle array over the cycles done, a cycle the PC did not see interpolated from its
        neighbours in time (what whole-trial signal processing, Eq. 1 among it, takes)."""
        c = self.cycles_done
        if self.missed == 0:
            return values[:c]
        idx = self.seen_cycles()
        return np.interp(self.t_cycle[:c], self.t_cycle[idx], values[idx])

    def row(self, k: int) -> tuple[float, float, float, float, float, float]:
        """Cycle ``k`` as one record row: ``(t_s, z_m, zad_m, z_meas_m, f_meas_n, f_damping_n)``.

        ``t``, ``z``, ``zad`` and ``z'meas`` are those of the command instant t_k. The forces are
        F' and Fd of the newest 1 ms step the command of cycle k was computed with (the step
        ending at t_k); at cycle 0, where no step has run, the force the loop starts from (F' =
        m_exp g, static equilibrium) and Fd = 0. The server's record and ``virtual --record``
        are both made by this method. At a cycle the PC did not see, ``zad`` and ``z'meas`` are
        NaN (no measurement came, no command left); the model's z and the steps' forces are there.
        """
        i = k * self.every - 1
        if k == 0 or i >= self.steps_done:
            f, fd = (self.force_start, 0.0) if k == 0 else (float("nan"), float("nan"))
        else:
            f, fd = float(self.force_meas[i]), float(self.force_damping[i])
        return (float(self.t_cycle[k]), float(self.z_cycle[k]), float(self.z_command[k]), float(self.z_meas[k]),
                f, fd)

    def e_rms_rel(self) -> float:
        """RMS(e_track) / max|z| over the cycles the PC saw (the paper's relative tracking error)."""
        idx = self.seen_cycles()
        e = self.e_track[idx]
        return float(np.sqrt(np.mean(e * e)) / np.max(np.abs(self.z_cycle[: self.cycles_done])))

    def e_rms_by_direction(self) -> tuple[float, float]:
        """RMS(e_track) (m) while the interface moves down, and while it moves up (cycles seen)."""
        c = self.cycles_done
        if c < 3:
            return float("nan"), float("nan")
        v = np.gradient(self.z_cycle[:c])
        e = self.e_track[:c]
        if self.missed:
            v, e = v[self.seen[:c]], e[self.seen[:c]]
        down, up = e[v < 0], e[v > 0]
        rms = lambda x: float(np.sqrt(np.mean(x * x))) if x.size else float("nan")  # noqa: E731
        return rms(down), rms(up)

    def e_max(self) -> float:
        return float(np.max(np.abs(self.e_track[self.seen_cycles()])))

    def npc_max_force(self) -> float:
        return float(np.max(np.abs(self.force_damping[: self.steps_done]), initial=0.0))

    def npc_energy(self, dt: float) -> float:
        """Energy the NPC dissipated (J): sum of Fd zdot dt."""
        n = self.steps_done
        return float(np.sum(self.force_damping[:n] * self.zdot[:n]) * dt)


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
FLAG_MISSED = 64  # a cycle the PC did not see (virtual record): no measurement, no command

TRIAL_PHASE = 1


def trial_rows(rec: TrialRecord, trial: int, t0_s: float = 0.0, ipoc0: int = 0) -> np.ndarray:
    """The rows of one virtual trial: cycle numbers as ``ipoc``, no latency, no flags."""
    n = rec.cycles_done
    rows = np.full((n, len(COLUMNS)), np.nan)
    for k in range(n):
        t, z, zad, zm, f, fd = rec.row(k)
        rows[k] = (ipoc0 + k, t0_s + t, TRIAL_PHASE, trial, k, z, zad, zm, f, fd, np.nan,
                   0 if rec.seen[k] else FLAG_MISSED)
    return rows


class RecordWriter:
    """A record CSV being written: header at once, rows as they come, fsync on :meth:`sync`.

    It is also a server run's listener (:class:`rthshil.rsi.listener.Listener`): the rows reach
    it every 50 ms (:meth:`on_rows`), it syncs once a second (:meth:`on_second`) and closes at
    the end (:meth:`stop`), so a killed server leaves a readable file up to its last second.
    """

    def __init__(self, path: str | Path, columns: tuple[str, ...] | list[str] = COLUMNS,
                 formats: list[str] | None = None):
        """``columns`` and their ``formats``: the one-axis record's unless given (a multi-axis
        record's, :func:`rthshil.control.multirecord.columns`)."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._formats = FORMATS if formats is None else formats
        self._fh = self.path.open("w", buffering=1 << 16)
        self._fh.write(",".join(columns) + "\n")
        self.sync()

    def write(self, rows: np.ndarray) -> None:
        if len(rows):
            np.savetxt(self._fh, rows, delimiter=",", fmt=self._formats)

    def sync(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self.sync()
            self._fh.close()

    # -- as a listener of a server run --------------------------------------------------------------
    def on_rows(self, rows: np.ndarray) -> None:
        self.write(rows)

    def on_tick(self) -> None:
        pass

    def on_second(self, status: dict) -> None:
        self.sync()

    def stop(self) -> None:
        self.close()


def read_record(path: str | Path) -> np.ndarray:
    """A record CSV as an array (columns as :data:`COLUMNS`)."""
    with open(path) as fh:
        fh.readline()  # the header
        body = fh.read()
    if not body.strip():  # the header alone: a run killed before its first rows reached the file
        return np.empty((0, len(COLUMNS)))
    return np.atleast_2d(np.loadtxt(body.splitlines(), delimiter=","))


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
