"""The trial driver: settle, trial, return, trial after trial (pure, no clock).

:class:`TrialDriver` runs a campaign of trials of one :class:`~rthshil.hybrid.HybridLoop`,
one call of :meth:`~TrialDriver.cycle` per command cycle, in the same way for every harness:

* ``settle`` (``settle_cycles``): the command holds the start; the robot comes to rest.
* ``trial``: one trial of the hybrid loop. Its first cycle takes the measured position as the
  start pose (``z'meas = z0 + (p - p_start)``, so a robot's absolute pose in any frame works);
  the later cycles take the force samples of their steps. The trial ends when all cycles have
  run (Eq. 1 is applied, :meth:`HybridLoop.end_trial`), or is aborted (:meth:`abort_trial`;
  the numerical model left ``divergence_limit_m``): then it is not learned from.
* ``return`` (``return_cycles``): the command is ramped back to the start (raised cosine).
* then the next trial's ``settle``, or ``done``.

A phase of zero cycles passes within the same call, so the virtual experiment, which resets
its plant between trials, runs trial after trial with no settle or return. The server's
``rths`` task drives the robot through all three. Each trial's figures are a
:class:`TrialResult`, the one summary type of the virtual, server and loopback runs.
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass
from typing import Literal, Sequence

import numpy as np

from .alignment import aligned_error, contact_onset
from .hybrid import HybridLoop
from .record import TrialRecord

Phase = Literal["settle", "trial", "return", "done"]
PHASE_CODES: dict[str, int] = {"settle": 0, "trial": 1, "return": 2, "done": 3}


@dataclass
class TrialResult:
    """One trial's figures (SI units)."""

    trial: int
    e_rms_rel: float
    e_max_m: float
    npc_max_force_n: float
    npc_energy_j: float
    max_abs_deviation_m: float
    completed: bool  # every cycle of the trial ran
    learned: bool  # Eq. 1 was applied from it
    stable: bool  # completed, finite, no fault
    e_rms_moving_down_m: float = math.nan
    e_rms_moving_up_m: float = math.nan
    invalid_force_samples: int = 0
    reason: str | None = None  # why the trial was aborted
    simulated_s: float = 0.0  # integrated time: steps done x dt
    repeated: bool = False  # aborted and run again (spoiled by the host, not by the experiment)
    commands_clipped: int = 0  # commands zad bounded to z0 +- the command limit
    nonfinite_measurements: int = 0  # z'meas that were NaN: the last command was held
    contact_onset_s: float | None = None  # first contact, from F' (rthshil.control.alignment.contact_onset)
    missed_cycles: int = 0  # cycles the PC did not see (datagram lost or late): caught up, not measured
    # delay-aware ILC (ilc.align): the measurement-side delay learned with, and the error at the robot
    measurement_delay_ms: float | None = None
    e_rms_rel_aligned: float | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def summarize_trial(trial: int, rec: TrialRecord, z0: float, dt: float, cycles: int, learned: bool,
                    reason: str | None = None, invalid_force_samples: int = 0) -> TrialResult:
    """The figures of one trial from its record."""
    n = rec.cycles_done
    dev = float(np.max(np.abs(rec.z_cycle[:n] - z0))) if n else math.nan
    completed = n == cycles
    stable = reason is None and completed and math.isfinite(dev)
    down, up = rec.e_rms_by_direction()
    return TrialResult(trial, rec.e_rms_rel() if n > 2 else math.nan, rec.e_max() if n else math.nan,
                       rec.npc_max_force(), rec.npc_energy(dt), dev, completed, learned, stable, down, up,
                       invalid_force_samples, reason, rec.steps_done * dt, commands_clipped=rec.command_clipped,
                       nonfinite_measurements=rec.faults, missed_cycles=rec.missed,
                       contact_onset_s=contact_onset(rec.t_step[: rec.steps_done], rec.force_meas[: rec.steps_done],
                                                     rec.force_start))


class TrialDriver:
    """Settle, trial and return around a hybrid loop, for ``trials`` trials."""

    def __init__(self, loop: HybridLoop, trials: int, settle_cycles: int = 0, return_cycles: int = 0,
                 divergence_limit_m: float = math.inf):
        if trials < 1:
            raise ValueError(f"a campaign needs at least 1 trial, got {trials}")
        if settle_cycles < 0 or return_cycles < 0:
            raise ValueError("settle and return take zero or more cycles")
        self.loop = loop
        self.trials = trials
        self.settle_cycles, self.return_cycles = settle_cycles, return_cycles
        self.divergence_limit = divergence_limit_m
        self.z0 = loop.z0
        self.phase: Phase = "settle"
        self.trial = 0
        self.results: list[TrialResult] = []
        self.first_record: TrialRecord | None = None
        self.last_record: TrialRecord | None = None
        self._row_k: int | None = None  # the last call's trial cycle, None outside a trial
        self._row_record: TrialRecord | None = None
        self._in_phase = 0  # cycles spent in the present phase
        self._p_start = 0.0
        self._command = loop.z0
        self._return_from = 0.0
        self._invalid = 0
        self._taint: str | None = None
        self.repeats = 0  # trials aborted and run again
        self.held = False  # an operator's hold: the next trial waits in settle until released

    @property
    def finished(self) -> bool:
        return self.phase == "done"

    @property
    def row(self) -> tuple[float, ...] | None:
        """``(phase, trial, k, z, zad, z'meas, F', Fd)`` of the last call's trial cycle (made on
        demand: the virtual experiment never asks), None if the call was outside a trial."""
        k = self._row_k
        if k is None:
            return None
        _, z, zad, zm, f, fd = self._row_record.row(k)  # type: ignore[union-attr]
        return (PHASE_CODES["trial"], self.trial, k, z, zad, zm, f, fd)

    @property
    def command(self) -> float:
        """The last command returned (m, interface coordinates)."""
        return self._command

    @property
    def wants_forces(self) -> bool:
        """The next call integrates: it needs the force samples of its steps."""
        return self.phase == "trial" and self.loop.record.cycles_done > 0

    def taint(self, reason: str) -> None:
        """Something wrong reached the present trial (a rejected measurement): when it ends it is
        not learned from, and it is run again."""
        if self.phase == "trial" and self._taint is None:
            self._taint = reason

    @property
    def invalid_force_samples(self) -> int:
        """Stale or invalid force samples in the present (or last) trial."""
        return self._invalid

    def count_invalid_forces(self, n: int) -> None:
        """Force samples of this trial that were stale or invalid (they reach the result)."""
        self._invalid += n

    def cycle(self, position_m: float, forces: Sequence[float] = (), cycles: int = 1, ready: bool = True) -> float:
        """One command cycle: the measured position (m, any frame), the force samples of the
        steps since the last cycle, the cycles since the last call. Returns the command (m,
        interface coordinates: ``z0`` is the start). ``ready`` False holds the settle phase
        (the next trial starts only when the sensor delivers), as does :attr:`held`."""
        self._row_k = None
        if self.phase == "settle":
            if self._in_phase < self.settle_cycles or not ready or self.held:
                self._in_phase += cycles
                return self.z0
            self._begin_trial(position_m)
            return self._trial_cycle(position_m, ())
        if self.phase == "trial":
            return self._trial_cycle(position_m, forces)
        if self.phase == "return":
            self._in_phase += cycles
            frac = min(1.0, self._in_phase / self.return_cycles) if self.return_cycles else 1.0
            self._command = self.z0 + self._return_from * (0.5 + 0.5 * math.cos(math.pi * frac))
            if frac >= 1.0:
                self._command = self.z0
                self._next_phase("done" if self.trial >= self.trials else "settle")
                if self.phase == "settle" and self.settle_cycles == 0 and not self.held:
                    self._begin_trial(position_m)
                    return self._trial_cycle(position_m, ())
            return self._command
        return self.z0

    def _next_phase(self, phase: Phase) -> None:
        self.phase = phase
        self._in_phase = 0

    def _begin_trial(self, position_m: float) -> None:
        self.trial += 1
        self._next_phase("trial")
        self._p_start = position_m
        self._invalid = 0
        self._taint = None
        self.loop.start_trial()

    def _trial_cycle(self, position_m: float, forces: Sequence[float]) -> float:
        loop = self.loop
        z_meas = self.z0 + (position_m - self._p_start)
        zad = loop.cycle(z_meas, forces)
        self._row_k = loop.record.cycles_done - 1
        self._row_record = loop.record
        self._command = zad
        if not abs(loop.numerical.z - self.z0) < self.divergence_limit:  # diverged (or NaN)
            self.abort_trial(f"diverged: the numerical interface left z0 +- {self.divergence_limit:g} m")
        elif loop.finished:
            if self._taint is not None:
                self._close(loop.abort_trial(), learned=False, reason=self._taint, repeat=True)
            else:
                self._close(loop.end_trial(), learned=True, reason=None)
        return zad

    def abort_trial(self, reason: str, repeat: bool = False) -> None:
        """End the present trial without learning from it; the command returns to the start.
        With ``repeat`` the trial is run again (it was spoiled by the host, not the experiment)."""
        if self.phase != "trial" or not self.loop.open:
            return
        self._close(self.loop.abort_trial(), learned=False, reason=reason, repeat=repeat)

    def _close(self, rec: TrialRecord, learned: bool, reason: str | None, repeat: bool = False) -> None:
        loop = self.loop
        learned = learned and loop.learnable(rec)
        result = summarize_trial(self.trial, rec, self.z0, loop.dt, loop.cycles, learned, reason, self._invalid)
        if loop.scenario.ilc.align != "none" and rec.cycles_done > 2:
            c = rec.cycles_done
            e = aligned_error(rec.t_cycle[:c], rec.z_cycle[:c], rec.filled(rec.z_meas), loop.measurement_delay_s)
            result.measurement_delay_ms = loop.measurement_delay_s * 1e3
            result.e_rms_rel_aligned = float(np.sqrt(np.mean(e * e)) / np.max(np.abs(rec.z_cycle[:c])))
        result.repeated = repeat
        self.results.append(result)
        if repeat:
            self.trial -= 1
            self.repeats += 1
        self.first_record = self.first_record or rec
        self.last_record = rec
        self._return_from = self._command - self.z0
        self._next_phase("return")
        if self.return_cycles == 0:
            self._command = self.z0
            self._next_phase("done" if self.trial >= self.trials else "settle")

    def stop(self) -> None:
        """No more trials: a trial running is aborted, the campaign is done after the return."""
        self.abort_trial("stopped")
        self.trials = self.trial


def print_progress(r: TrialResult, stream=sys.stderr, extra: str = "") -> None:
    print(
        f"trial {r.trial:3d}  e_rms_rel {r.e_rms_rel:.3e}  e_max {r.e_max_m:.2e} m  "
        f"NPC max {r.npc_max_force_n:.3f} N, {r.npc_energy_j:.2e} J" + extra
        + ("" if r.stable else f"  UNSTABLE{f' ({r.reason})' if r.reason else ''}"),
        file=stream, flush=True,
    )
