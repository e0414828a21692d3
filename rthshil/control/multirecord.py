"""What a multi-axis trial recorded (:class:`MultiAxisRecord`), its figures, and its rows.

The arrays of :class:`~rthshil.control.record.TrialRecord` with one column per axis (SI: m and
N on translations, rad and N m on rotations). The record file has the one-axis columns' meaning
per axis, named by axis: ``x_m``, ``xad_m``, ``x_meas_m``, ``fx_meas_n``, ``fx_damping_n``, ...,
``b_rad``, ``bad_rad``, ``b_meas_rad``, ``mb_meas_nm``, ``mb_damping_nm`` (:func:`columns`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.axes import is_rotation
from .record import TrialRecord


@dataclass
class MultiAxisRecord:
    axes: tuple[str, ...]
    t_step: np.ndarray  # (steps,)
    z: np.ndarray  # (steps, n): the numerical interface position at each step's start
    zdot: np.ndarray
    force_meas: np.ndarray  # F' per axis
    force_damping: np.ndarray  # Fd per axis (Eq. 2)
    force_ad: np.ndarray
    t_cycle: np.ndarray  # (cycles,)
    z_cycle: np.ndarray  # (cycles, n)
    z_meas: np.ndarray
    e_track: np.ndarray
    z_command: np.ndarray
    delta_ilc: np.ndarray  # (cycles, n): the dILC used in this trial
    z0: np.ndarray  # (n,): the start
    force_start: np.ndarray  # (n,)
    every: int = 4
    observed: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (cycles, m): the numerical's other outputs
    cycles_done: int = 0
    steps_done: int = 0
    command_clipped: int = 0
    faults: int = 0

    def row(self, k: int) -> tuple[float, ...]:
        """Cycle ``k`` as ``(t_s, then per axis: z, zad, z'meas, F', Fd)`` (the columns of
        :func:`columns` after ``trial`` and ``k``; forces as the one-axis row's, of the newest
        step the command was computed with, at k = 0 the start's)."""
        i = k * self.every - 1
        if k == 0:
            f, fd = self.force_start.tolist(), [0.0] * len(self.axes)
        elif i < self.steps_done:
            f, fd = self.force_meas[i].tolist(), self.force_damping[i].tolist()
        else:
            f = fd = [math.nan] * len(self.axes)
        columns = zip(self.z_cycle[k].tolist(), self.z_command[k].tolist(), self.z_meas[k].tolist(), f, fd)
        return (float(self.t_cycle[k]), *(v for axis in columns for v in axis))

    def moved(self) -> np.ndarray:
        """max |z - z0| per axis over the trial's cycles (m, rad)."""
        c = self.cycles_done
        return np.max(np.abs(self.z_cycle[:c] - self.z0), axis=0) if c else np.full(len(self.axes), np.nan)

    def scale(self) -> np.ndarray:
        """What a relative error divides by, per axis: max |z| (the paper's: on z the absolute
        height, as in one axis), on an axis that starts at 0 its excursion."""
        c = self.cycles_done
        return np.max(np.abs(self.z_cycle[:c]), axis=0)

    def e_rms_rel_axes(self) -> dict[str, float]:
        """RMS(e_track) / max|z| per axis (the one-axis figure on each)."""
        c = self.cycles_done
        if c < 3:
            return {a: math.nan for a in self.axes}
        e = self.e_track[:c]
        rms = np.sqrt(np.mean(e * e, axis=0))
        return {a: float(r / s) if s > 0 else math.nan for a, r, s in zip(self.axes, rms, self.scale())}

    def e_rms_rel(self) -> float:
        """Over all axes: the norm of the axes' RMS errors over the norm of their scales (for one
        axis the one-axis figure)."""
        c = self.cycles_done
        if c < 3:
            return math.nan
        e = self.e_track[:c]
        return float(np.sqrt(np.sum(np.mean(e * e, axis=0))) / np.sqrt(np.sum(self.scale() ** 2)))

    def e_max(self) -> np.ndarray:
        c = self.cycles_done
        return np.max(np.abs(self.e_track[:c]), axis=0)

    def npc_max_force(self) -> np.ndarray:
        return np.max(np.abs(self.force_damping[: self.steps_done]), axis=0, initial=0.0)

    def npc_energy(self, dt: float) -> np.ndarray:
        n = self.steps_done
        return np.sum(self.force_damping[:n] * self.zdot[:n], axis=0) * dt


def axis_record(rec: MultiAxisRecord, j: int) -> TrialRecord:
    """Axis ``j`` of a multi-axis record as a one-axis :class:`~rthshil.control.record.TrialRecord`
    (views, no copies): what the one-axis analyses (the self-tuning ILC's identification, the
    delay-aware error) take."""
    s, c = len(rec.t_step), len(rec.t_cycle)
    return TrialRecord(rec.t_step, rec.z[:, j], rec.zdot[:, j], rec.force_meas[:, j], rec.force_damping[:, j],
                       rec.force_ad[:, j], np.zeros(s), rec.t_cycle, rec.z_cycle[:, j], rec.z_meas[:, j],
                       rec.e_track[:, j], rec.z_command[:, j], rec.delta_ilc[:, j], np.ones(c, dtype=bool),
                       float(rec.force_start[j]), rec.every, rec.cycles_done, rec.steps_done, rec.command_clipped,
                       rec.faults)


def columns(axes: tuple[str, ...]) -> list[str]:
    """The record's columns: ``trial``, ``k``, ``t_s``, then per axis its position, command,
    measured position, force and NPC force (named by axis and unit)."""
    out = ["trial", "k", "t_s"]
    for a in axes:
        u, fu, f = ("rad", "nm", "m") if is_rotation(a) else ("m", "n", "f")
        out += [f"{a}_{u}", f"{a}ad_{u}", f"{a}_meas_{u}", f"{f}{a}_meas_{fu}", f"{f}{a}_damping_{fu}"]
    return out


def axis_columns(axes: tuple[str, ...]) -> list[str]:
    """Per axis: its position, command, measured position, force and NPC force (by axis and unit)."""
    return columns(axes)[3:]


def server_columns(axes: tuple[str, ...]) -> list[str]:
    """A server's (and the loopback's) multi-axis record: the one-axis record's columns
    (:data:`rthshil.control.record.COLUMNS`) with the physics columns per axis."""
    return ["ipoc", "t_s", "phase", "trial", "k", *axis_columns(axes), "latency_us", "flags"]


def server_formats(axes: tuple[str, ...]) -> list[str]:
    return ["%d", "%.6f", "%d", "%d", "%d"] + formats(axes)[3:] + ["%.1f", "%d"]


def formats(axes: tuple[str, ...]) -> list[str]:
    return ["%d", "%d", "%.6f"] + ["%.9g", "%.9g", "%.9g", "%.6g", "%.6g"] * len(axes)


def rows(rec: MultiAxisRecord, trial: int, t0_s: float = 0.0) -> np.ndarray:
    """The trial's rows (one per cycle done), in :func:`columns` order."""
    out = np.array([(trial, k, *rec.row(k)) for k in range(rec.cycles_done)], dtype=float)
    if len(out):
        out[:, 2] += t0_s
    return out.reshape(rec.cycles_done, 3 + 5 * len(rec.axes))
