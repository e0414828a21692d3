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
from typing import Callable, Generator, Iterator, Literal, Sequence

import numpy as np

from ..base.config import ConfigError
from ..model.axes import is_rotation
from ..model.multireference import MultiAxisReference
from ..model.reference import ReferenceSolution
from .alignment import aligned_error, contact_onset
from .fidelity import Fidelity
from .hybrid import HybridLoop
from .multiaxis import MultiAxisLoop
from .multirecord import MultiAxisRecord
from .parts import at_once
from .record import TrialRecord
from .touchoff import TouchOff

Phase = Literal["touch-off", "settle", "trial", "return", "done"]
PHASE_CODES: dict[str, int] = {"settle": 0, "trial": 1, "return": 2, "done": 3, "touch-off": 4}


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
    # against the reference solution (rthshil.control.fidelity), when the run has one
    z_meas_vs_ref_rms_m: float | None = None
    force_vs_ref_rms_n: float | None = None
    contact_onset_error_ms: float | None = None
    # a multi-axis trial (rthshil.control.multiaxis): e_rms_rel per axis, and each axis' own figures
    # (e_max, npc_max_force, npc_energy_j, max_abs_deviation, against the reference); the scalar
    # figures above are then over all axes (e_rms_rel) or over the translations (m, N)
    e_rms_rel_axes: dict[str, float] | None = None
    axes: dict[str, dict[str, float]] | None = None

    def as_dict(self) -> dict:
        out = asdict(self)
        if self.axes is None:  # a one-axis trial: the fields it always had
            del out["e_rms_rel_axes"], out["axes"]
        return out


def summarize_trial(trial: int, rec: TrialRecord, z0: float, dt: float, cycles: int, learned: bool,
                    reason: str | None = None, invalid_force_samples: int = 0,
                    fidelity: Fidelity | None = None) -> TrialResult:
    """The figures of one trial from its record (against the reference, with ``fidelity``)."""
    n = rec.cycles_done
    dev = float(np.max(np.abs(rec.z_cycle[:n] - z0))) if n else math.nan
    completed = n == cycles
    stable = reason is None and completed and math.isfinite(dev)
    down, up = rec.e_rms_by_direction()
    onset = contact_onset(rec.t_step[: rec.steps_done], rec.force_meas[: rec.steps_done], rec.force_start)
    result = TrialResult(trial, rec.e_rms_rel() if n > 2 else math.nan, rec.e_max() if n else math.nan,
                         rec.npc_max_force(), rec.npc_energy(dt), dev, completed, learned, stable, down, up,
                         invalid_force_samples, reason, rec.steps_done * dt, commands_clipped=rec.command_clipped,
                         nonfinite_measurements=rec.faults, missed_cycles=rec.missed, contact_onset_s=onset)
    if fidelity is not None:
        f = fidelity.of(rec, onset)
        result.z_meas_vs_ref_rms_m = f.z_meas_vs_ref_rms_m
        result.force_vs_ref_rms_n = f.force_vs_ref_rms_n
        result.contact_onset_error_ms = f.contact_onset_error_ms
    return result


def multi_axis_result(trial: int, rec: MultiAxisRecord, loop: MultiAxisLoop, learned: bool, reason: str | None,
                      invalid_force_samples: int = 0, reference: MultiAxisReference | None = None
                      ) -> Generator[None, None, TrialResult]:
    """The figures of one multi-axis trial, in three parts (tracking; the NPC's and the contact's;
    against the reference), 0.5 to 0.85 ms each on the server's loop with three axes, where at
    once they took 1.6 to 1.8 ms after a reply: :class:`TrialResult` with the scalar figures over all
    axes (``e_rms_rel``) or over the translations (m, N; energy over all axes, J), and per axis."""
    axes, c = rec.axes, rec.cycles_done
    trans = np.array([not is_rotation(a) for a in axes])
    moved, e_max = rec.moved(), (rec.e_max() if c else np.full(len(axes), math.nan))
    e_rms_rel, e_rms_rel_axes = rec.e_rms_rel(), rec.e_rms_rel_axes()
    yield
    f_max, energy = rec.npc_max_force(), rec.npc_energy(loop.dt)
    per_axis: dict[str, dict[str, float]] = {
        a: {"e_max": float(e_max[j]), "npc_max_force": float(f_max[j]), "npc_energy_j": float(energy[j]),
            "max_abs_deviation": float(moved[j])} for j, a in enumerate(axes)}
    completed = c == loop.cycles
    first = lambda x: float(np.max(x[trans])) if trans.any() else math.nan  # noqa: E731
    dev = first(moved) if c else math.nan
    stable = reason is None and completed and bool(np.all(np.isfinite(moved)))
    onset = None
    if "z" in axes and rec.steps_done:
        iz = axes.index("z")
        onset = contact_onset(rec.t_step[: rec.steps_done], rec.force_meas[: rec.steps_done, iz],
                              float(rec.force_start[iz]))
    result = TrialResult(trial, e_rms_rel, first(e_max), first(f_max), float(np.sum(energy)), dev, completed,
                         learned, stable, invalid_force_samples=invalid_force_samples, reason=reason,
                         simulated_s=rec.steps_done * loop.dt, commands_clipped=rec.command_clipped,
                         nonfinite_measurements=rec.faults, contact_onset_s=onset,
                         e_rms_rel_axes=e_rms_rel_axes, axes=per_axis)
    if reference is not None and c:
        yield
        idx = np.clip(np.arange(c) * rec.every, 0, max(rec.steps_done - 1, 0))
        f = reference.rms_against(rec.z_meas[:c], rec.force_ad[idx])
        for j, a in enumerate(axes):
            per_axis[a]["z_meas_vs_ref_rms"] = float(f["z"][j])
            per_axis[a]["force_vs_ref_rms"] = float(f["force"][j])
        result.z_meas_vs_ref_rms_m = float(np.sqrt(np.sum(f["z"][trans] ** 2))) if trans.any() else None
        result.force_vs_ref_rms_n = float(np.sqrt(np.sum(f["force"][trans] ** 2))) if trans.any() else None
    return result


def _finite(x) -> bool:
    """A measured position (a float, or one per axis) that is finite on every axis."""
    if isinstance(x, float):
        return math.isfinite(x)
    if isinstance(x, list):
        return all(math.isfinite(v) for v in x)
    return bool(np.all(np.isfinite(x)))


class TrialDriver:
    """Settle, trial and return around a hybrid loop, for ``trials`` trials."""

    def __init__(self, loop: HybridLoop | MultiAxisLoop, trials: int, settle_cycles: int = 0, return_cycles: int = 0,
                 divergence_limit_m: float = math.inf, reference: ReferenceSolution | MultiAxisReference | None = None,
                 touch_off: bool = False):
        if trials < 1:
            raise ValueError(f"a campaign needs at least 1 trial, got {trials}")
        if settle_cycles < 0 or return_cycles < 0:
            raise ValueError("settle and return take zero or more cycles")
        self.loop = loop
        self.trials = trials
        self.settle_cycles, self.return_cycles = settle_cycles, return_cycles
        self.divergence_limit = divergence_limit_m
        self.z0 = loop.z0
        self._z0_floats = loop.z0.tolist() if isinstance(loop.z0, np.ndarray) else None  # per axis, as floats
        self.fidelity: Fidelity | None = None
        self.multi_reference: MultiAxisReference | None = None
        if isinstance(loop, MultiAxisLoop):  # several axes: the trial driver's phases on every axis at once
            if touch_off:
                raise ConfigError("the touch-off probes one axis: not for a multi-axis scenario (leave --touch-off out)")
            if reference is not None and not isinstance(reference, MultiAxisReference):
                raise TypeError("a multi-axis loop is scored against a MultiAxisReference")
            self.multi_reference = reference
            self.touch_off = None
            self._init_state(touch_off)
            return
        # every trial against the reference solution, when there is one (rthshil.control.fidelity)
        assert not isinstance(reference, MultiAxisReference)
        self.fidelity = None if reference is None else Fidelity(reference, loop.scenario.static_interface_force_n)
        # the touch-off before the first trial (rthshil.control.touchoff): its offset moves the
        # interface's zero, every command after it is the model's plus the offset
        sc = loop.scenario
        if touch_off and not sc.specimen.has_contact:
            raise ConfigError(f"the touch-off probes for the contact specimen's ground: a '{sc.specimen.model}' "
                              "specimen has none (leave --touch-off out)")
        self.touch_off = (TouchOff(sc.touch_off, loop.z0, loop.z0 - sc.y0, sc.static_interface_force_n,
                                   sc.solver.command_period_s, loop.dt) if touch_off else None)
        self._init_state(touch_off)

    def _init_state(self, touch_off: bool) -> None:
        loop = self.loop
        self.offset = 0.0
        self.fault: str | None = None  # the campaign could not run (a touch-off refused)
        self._p_home: float | None = None  # the first position seen: where the interface's frame is z0
        self._aux_row: tuple[float, ...] | None = None
        self.phase: Phase = "touch-off" if touch_off else "settle"
        self.trial = 0
        self._results: list[TrialResult] = []
        self._first_record: TrialRecord | MultiAxisRecord | None = None
        self._last_record: TrialRecord | MultiAxisRecord | None = None
        # the closing of a trial that ended (learning from it axis by axis, its result): in parts,
        # one after each reply (finish_part), or all at once (finish_trial) before the next trial
        # starts or a result is asked for
        self._closing: Iterator[None] | None = None
        self._row_k: int | None = None  # the last call's trial cycle, None outside a trial
        self._row_record: TrialRecord | MultiAxisRecord | None = None
        self._in_phase = 0  # cycles spent in the present phase
        self._command = loop.z0
        self._return_from = loop.z0
        self._invalid = 0
        self._taint: str | None = None
        self.repeats = 0  # trials aborted and run again
        self.held = False  # an operator's hold: the next trial waits in settle until released

    @property
    def finished(self) -> bool:
        return self.phase == "done"

    @property
    def results(self) -> list[TrialResult]:
        self.finish_trial()
        return self._results

    @property
    def results_made(self) -> list[TrialResult]:
        """The results made so far, a trial still closing not closed for it (what an observer
        that looks every few milliseconds reads: it must not run the closing's parts at once)."""
        return self._results

    @property
    def first_record(self) -> TrialRecord | MultiAxisRecord | None:
        self.finish_trial()
        return self._first_record

    @property
    def last_record(self) -> TrialRecord | MultiAxisRecord | None:
        self.finish_trial()
        return self._last_record

    def finish_trial(self) -> None:
        """Close the trial that ended (Eq. 1 learns from it and its result is made): whatever of
        its closing :meth:`finish_part` has not yet done, at once. Before the next trial starts,
        when a result is asked for, and at :meth:`stop`."""
        closing, self._closing = self._closing, None
        if closing is not None:
            for _ in closing:
                pass

    def finish_part(self) -> None:
        """One part of a trial's closing: Eq. 1 on one axis (or the coupled learning's error),
        then the trial's result. The cycle that ends a trial returns its command first; the
        server runs one part after each reply, so that no part keeps the robot's next datagram
        waiting (a three-axis closing at once took 3 to 9 ms on a loaded 2-core host: late
        packets). Nothing to do in any other cycle."""
        if self._closing is not None:
            try:
                next(self._closing)
            except StopIteration:
                self._closing = None

    @property
    def home(self) -> float:
        """Where a trial starts (m, interface coordinates): ``z0``, moved by the touch-off's offset."""
        return self.z0 + self.offset

    def measured(self, position_m: float) -> float:
        """A measured position in interface coordinates (m): ``z0`` is where the robot was first
        seen, at its start pose with no correction. One frame for the whole campaign, the
        touch-off's and every trial's: a robot that rests below its command (a joint loop's sag
        under gravity) is seen to, as the specimen feels it, where a frame re-zeroed at each
        trial's start would hide it and move the specimen's contact by the sag."""
        assert self._p_home is not None
        if isinstance(position_m, list):  # one float per axis (the server's, each cycle: no numpy call)
            assert self._z0_floats is not None
            return [z + (p - h) for z, p, h in zip(self._z0_floats, position_m, self._p_home)]  # type: ignore[arg-type]
        return self.z0 + (position_m - self._p_home)

    @property
    def row(self) -> tuple[float, ...] | None:
        """``(phase, trial, k, z, zad, z'meas, F', Fd)`` of the last call's trial cycle (made on
        demand: the virtual experiment never asks), None if the call was outside a trial. A
        touch-off cycle's row has its command, the measured position and the newest force."""
        k = self._row_k
        if k is None:
            return self._aux_row
        if isinstance(self._row_record, MultiAxisRecord):
            assert isinstance(self.loop, MultiAxisLoop)
            self.loop.write_record()  # the cycle's rows, which it left until after its reply
            return (PHASE_CODES["trial"], self.trial, k, *self._row_record.row(k)[1:])
        _, z, zad, zm, f, fd = self._row_record.row(k)  # type: ignore[union-attr]
        return (PHASE_CODES["trial"], self.trial, k, z, zad, zm, f, fd)

    @property
    def command(self) -> float:
        """The last command returned (m, interface coordinates)."""
        return self._command

    @property
    def wants_forces(self) -> bool:
        """The next call integrates: it needs the force samples of its steps."""
        return self.phase == "touch-off" or (self.phase == "trial" and self.loop.record.cycles_done > 0)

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

    def advance(self, forces: list) -> None:
        """The next trial cycle's steps integrated ahead of it over ``forces``
        (:meth:`~rthshil.control.multiaxis.MultiAxisLoop.advance`; the one-axis loop integrates at
        its cycle). Nothing outside a trial that integrates."""
        if self.phase == "trial" and self.wants_forces and isinstance(self.loop, MultiAxisLoop):
            self.loop.advance(forces)

    def cycle(self, position_m: float, forces: Sequence[float] = (), cycles: int = 1, ready: bool = True) -> float:
        """One command cycle: the measured position (m, any frame), the force samples of the
        steps since the last cycle, the cycles since the last call. Returns the command (m,
        interface coordinates: ``z0`` is the start). ``ready`` False holds the settle phase
        (the next trial starts only when the sensor delivers), as does :attr:`held`."""
        self._row_k = None
        self._aux_row = None
        if self._p_home is None and not _finite(position_m):
            return self._command  # no frame from a position that is not one: hold, wait for the next
        if self.phase == "touch-off":
            return self._touch_off_cycle(position_m, forces, ready)
        if self._p_home is None:
            self._p_home = position_m
        if self.phase == "settle":
            if self._in_phase < self.settle_cycles or not ready or self.held:
                self._in_phase += cycles
                self._command = self.home
                return self._command
            self._begin_trial(position_m)
            return self._trial_cycle(position_m, ())
        if self.phase == "trial":
            return self._trial_cycle(position_m, forces)
        if self.phase == "return":
            self._in_phase += cycles
            frac = min(1.0, self._in_phase / self.return_cycles) if self.return_cycles else 1.0
            a, b = self._return_from, self._return_target()
            self._command = b + (a - b) * (0.5 + 0.5 * math.cos(math.pi * frac))
            if frac >= 1.0:
                self._command = b
                self._next_phase("done" if self.trial >= self.trials else "settle")
                if self.phase == "settle" and self.settle_cycles == 0 and not self.held:
                    self._begin_trial(position_m)
                    return self._trial_cycle(position_m, ())
            return self._command
        return self._command  # done: where the return ended (the start pose), or where a refused touch-off stopped

    def _return_target(self) -> float:
        """The start pose after the last trial, the corrected start between trials."""
        return self.z0 if self.trial >= self.trials else self.home

    def _touch_off_cycle(self, position_m: float, forces: Sequence[float], ready: bool) -> float:
        t = self.touch_off
        assert t is not None
        if self._p_home is None:
            if not ready:  # the probe starts when the sensor delivers
                return self._command
            self._p_home = position_m
        z = self.measured(position_m)
        self._command = t.cycle(z, forces)
        self._aux_row = (PHASE_CODES["touch-off"], 0, -1, math.nan, self._command, z,
                         float(forces[-1]) if len(forces) else math.nan, math.nan)
        if t.phase == "done":
            self.offset = t.offset_m or 0.0
            self._next_phase("settle")
        elif t.phase == "refused":
            self.fault = f"touch-off refused: {t.failed}"
            self.trials = 0
            self._next_phase("done")
        elif t.phase == "stopped":
            self._return_from = self._command
            self._next_phase("return")
        return self._command

    def _next_phase(self, phase: Phase) -> None:
        self.phase = phase
        self._in_phase = 0

    def _begin_trial(self, position_m: float) -> None:
        self.finish_trial()  # the last trial learned from before this one starts
        self.trial += 1
        self._next_phase("trial")
        self._invalid = 0
        self._taint = None
        z = self.measured(position_m)
        self.loop.start_trial(z - self.offset if self.offset else z)  # type: ignore[operator]

    def _trial_cycle(self, position_m: float, forces: Sequence[float]) -> float:
        loop, offset = self.loop, self.offset
        z_meas = self.measured(position_m)  # the model's frame: less the touch-off's offset, if there is one
        if offset:
            z_meas = z_meas - offset
        zad = loop.cycle(z_meas, forces)
        if offset:
            zad = zad + offset
        self._row_k = loop.record.cycles_done - 1
        self._row_record = loop.record
        self._command = zad
        if not loop.within(self.divergence_limit):  # diverged (or NaN)
            self.abort_trial(f"diverged: the numerical interface left z0 +- {self.divergence_limit:g} m")
        elif loop.finished:
            if self._taint is not None:
                self._close(at_once(loop.abort_trial), learned=False, reason=self._taint, repeat=True, later=True)
            else:
                self._close(loop.end_trial_steps, learned=True, reason=None, later=True)
        return zad

    def abort_trial(self, reason: str, repeat: bool = False) -> None:
        """End the present trial without learning from it; the command returns to the start.
        With ``repeat`` the trial is run again (it was spoiled by the host, not the experiment)."""
        if self.phase != "trial" or not self.loop.open:
            return
        self._close(at_once(self.loop.abort_trial), learned=False, reason=reason, repeat=repeat)

    def _close(self, end: Callable[[], Generator[None, None, TrialRecord | MultiAxisRecord]], learned: bool,
               reason: str | None, repeat: bool = False, later: bool = False) -> None:
        """End the trial: its phase now (the return, or the trial again), and ``end()`` (the
        loop's end of trial in parts: learn or not) with the trial's result now or, ``later``,
        in :meth:`finish_part` / :meth:`finish_trial`."""
        trial = self.trial
        if repeat:
            self.trial -= 1
            self.repeats += 1
        self._return_from = self._command
        self._next_phase("return")
        if self.return_cycles == 0:
            self._command = self._return_target()
            self._next_phase("done" if self.trial >= self.trials else "settle")
        self._closing = self._result(trial, end, learned, reason, repeat, self._invalid)
        if not later:
            self.finish_trial()

    def _result(self, trial: int, end: Callable[[], Generator[None, None, TrialRecord | MultiAxisRecord]],
                learned: bool, reason: str | None, repeat: bool, invalid: int) -> Iterator[None]:
        """``end()`` and trial ``trial``'s result from its record, in parts."""
        rec = yield from end()
        yield  # the result: a part of its own
        loop = self.loop
        learned = learned and loop.learnable(rec)  # type: ignore[arg-type]
        if isinstance(loop, MultiAxisLoop):
            assert isinstance(rec, MultiAxisRecord)
            result = yield from multi_axis_result(trial, rec, loop, learned, reason, invalid, self.multi_reference)
        else:
            assert isinstance(rec, TrialRecord)
            result = summarize_trial(trial, rec, self.z0, loop.dt, loop.cycles, learned, reason, invalid,
                                     self.fidelity)
        if isinstance(loop, HybridLoop) and loop.align != "none" and rec.cycles_done > 2:
            c = rec.cycles_done
            e = aligned_error(rec.t_cycle[:c], rec.z_cycle[:c], rec.filled(rec.z_meas), loop.measurement_delay_s)
            result.measurement_delay_ms = loop.measurement_delay_s * 1e3
            result.e_rms_rel_aligned = float(np.sqrt(np.mean(e * e)) / np.max(np.abs(rec.z_cycle[:c])))
        result.repeated = repeat
        self._results.append(result)
        self._first_record = self._first_record or rec
        self._last_record = rec

    def stop(self) -> None:
        """No more trials: a trial running is aborted (a touch-off ends), the campaign is done after
        the return to the start pose."""
        self.finish_trial()
        if self.phase == "touch-off" and self.touch_off is not None:
            self.touch_off.stop()
            self._return_from = self._command
            self._next_phase("return")
        self.abort_trial("stopped")
        self.trials = self.trial
        if self.phase == "return":  # to the start pose now, from where the command is
            self._return_from = self._command
            self._in_phase = 0


def print_progress(r: TrialResult, stream=sys.stderr, extra: str = "") -> None:
    print(
        f"trial {r.trial:3d}  e_rms_rel {r.e_rms_rel:.3e}  e_max {r.e_max_m:.2e} m  "
        f"NPC max {r.npc_max_force_n:.3f} N, {r.npc_energy_j:.2e} J" + extra
        + ("" if r.stable else f"  UNSTABLE{f' ({r.reason})' if r.reason else ''}"),
        file=stream, flush=True,
    )
