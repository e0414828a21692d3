"""The multirate hybrid step: the part of the RTHS loop that runs on the real-time PC.

Rates as in Kist et al.: the numerical substructure and the NPC at 1 kHz, the motion command
and the ILC at 250 Hz (every 4th step). :class:`HybridLoop` is driven by plain method calls,
one :meth:`~HybridLoop.cycle` per command cycle, with what arrived since the last one:

* the measured interface position ``z'meas`` (m), and
* the force samples ``F'`` (N) of the integrator steps since the last cycle, one per step
  and each taken at the start of its step (normally 4; more when datagrams were missed:
  the integrator catches up, time is never stretched).

Within a cycle each step computes ``Fd`` (Eq. 2) from the numerical velocity ``zdot``, the
held measured velocity ``z'dot_meas`` and its own force sample, feeds ``F'ad = F' + Fd`` to
the integrator and advances 1 ms. Then the new measurement arrives: ``z'dot_meas`` is
updated from successive measurements (held for the steps until the next one), the tracking
error ``e_track = z - z'meas`` is recorded, and the command is returned:

    zad = z + dILC + Kp (z - z'meas)         (bounded to z0 +- command_limit_m)

or, with a delay compensator (:mod:`rthshil.compensators`, ``[compensator]``), ``z`` replaced by
the compensator's command for it: ``zad = z0 + C(z - z0) + dILC + Kp (z - z'meas)``.

Cycle 0 (at t = 0) takes no force samples and returns the first command. A trial of
N command periods has N + 1 cycles; :meth:`end_trial` applies Eq. 1 for the next trial.
No clocks, sockets or threads: the virtual experiment, the server and the emulator all
drive this same object.
"""

from __future__ import annotations

from typing import Generator

import numpy as np

from ..model.scenario import Scenario
from ..model.substructure import make_numerical, numerical_substructure
from .alignment import learning_error
from .compensators import NoCompensation, make_compensator
from .ilc import IterativeLearningController
from .ilcauto import AutoTuner, apply_design, identify, interface_receptance, judge_trial
from .npc import PassivityController
from .parts import at_once
from .record import TrialRecord


class HybridLoop:
    """Numerical substructure + NPC + ILC + task-space P, stepped cycle by cycle."""

    def __init__(self, scenario: Scenario, method: str | None = None, command_limit_m: float = 0.1):
        self.scenario = scenario
        self.numerical = make_numerical(scenario, method)
        self.dt = scenario.solver.dt_s
        self.every = scenario.solver.command_every
        self.npc = PassivityController(scenario.npc, self.dt)
        self.cycles = scenario.trial_cycles + 1
        self.ilc = IterativeLearningController(scenario.ilc, self.cycles, scenario.solver.command_period_s)
        self.kp = scenario.kp
        self.command_limit = command_limit_m
        self.z0 = self.numerical.z
        self.trial = 0
        self.record = self._new_record()
        self._open = False
        self.compensator = make_compensator(scenario.compensator, scenario.solver.command_period_s)
        self._compensate = not isinstance(self.compensator, NoCompensation)
        self._extrapolate = scenario.npc.zdot_meas == "extrapolated"
        s = scenario.ilc
        self.align = s.align  # what Eq. 1 learns on (the auto tuner may choose it)
        self.tuner = self._auto_tuner(scenario) if s.tuning == "auto" and s.enabled else None
        self.measurement_delay_s = scenario.ilc.measurement_delay_s if scenario.ilc.align == "fixed" else 0.0
        self._delay_estimates: list[float] = []

    def _auto_tuner(self, scenario: Scenario) -> AutoTuner:
        """The self-tuning ILC, with the numerical substructure's interface receptance (linear
        models: computed here, once, before any trial runs)."""
        tuner = AutoTuner(scenario.ilc, scenario.solver.command_period_s, scenario.kp,
                          specimen_mass_kg=scenario.specimen.mass_kg,
                          specimen_stiffness_n_per_m=scenario.specimen.stiffness_n_per_m,
                          npc_t_lp_s=scenario.npc.t_lp_s)
        if scenario.numerical.opensees is None:
            tuner.receptance = interface_receptance(numerical_substructure(scenario), tuner.frequencies())
        return tuner

    def _new_record(self) -> TrialRecord:
        n, c = self.scenario.trial_steps, self.cycles
        z = np.zeros
        nan = lambda m: np.full(m, np.nan)  # noqa: E731  (a cycle never seen stays NaN)
        return TrialRecord(
            np.arange(n) * self.dt, z(n), z(n), z(n), z(n), z(n), z(n),
            np.arange(c) * self.scenario.solver.command_period_s, z(c), nan(c), nan(c), nan(c),
            self.ilc.delta.copy(), np.zeros(c, dtype=bool), self.scenario.static_interface_force_n, self.every,
        )

    def start_trial(self, z_meas_m: float | None = None) -> None:
        """Reset the substructure and the NPC to the trial's initial state; ``z_meas_m``: where
        the robot is seen at the start (default ``z0``), so that z'dot_meas starts at zero."""
        self.numerical.reset()
        self.npc.reset()
        self.record = self._new_record()
        self._zmeas_prev = self.z0 if z_meas_m is None else z_meas_m
        self._zdot_meas = self._zdot_meas_last = self._zdot_slope = 0.0
        self.compensator.reset()
        self._u_sent = 0.0
        self._zad_sent = self.z0
        self._force_ad = self.scenario.static_interface_force_n
        # dILC as floats: numpy scalars would carry numpy arithmetic down the whole
        # actuator/specimen chain (same values, several times the cost)
        self._delta = self.record.delta_ilc.tolist()
        self._open = True

    @property
    def open(self) -> bool:
        """A trial has started and has been neither ended nor aborted."""
        return self._open

    @property
    def finished(self) -> bool:
        """All cycles of the trial have run."""
        return self.record.cycles_done >= self.cycles

    def cycle(self, z_meas: float, forces) -> float:
        """One command cycle: integrate over ``forces`` (N, one per step), return zad (m)."""
        if not self._open:
            raise RuntimeError("start_trial() first")
        rec = self.record
        k = rec.cycles_done
        if k >= self.cycles:
            raise RuntimeError("the trial is over: end_trial() and start_trial()")
        num, npc = self.numerical, self.npc
        steps = 0
        zdm = self._zdot_meas
        slope = self._zdot_slope  # per step: 0 when held
        f_ad = self._force_ad
        i = rec.steps_done
        for f in forces:
            if num.k >= len(rec.z):
                break  # a late final cycle: no steps beyond the trial
            zdot = num.zdot
            fd = npc.step(zdot, zdm, f, f_ad)
            f_ad = f + fd
            rec.z[i] = num.z
            rec.zdot[i] = zdot
            rec.force_meas[i] = f
            rec.force_damping[i] = fd
            rec.force_ad[i] = f_ad
            rec.zdot_meas_held[i] = zdm
            num.step(f_ad)
            i += 1
            steps += 1
            zdm += slope
        rec.steps_done = i
        self._force_ad = f_ad
        if steps:
            v = (z_meas - self._zmeas_prev) / (steps * self.dt)
            if self._extrapolate:
                self._zdot_slope = (v - self._zdot_meas_last) / self.every
            self._zdot_meas = self._zdot_meas_last = v
        self._zmeas_prev = z_meas
        z = num.z
        e = z - z_meas
        # A catch-up cycle lands on the command instant its steps reached; the cycles it skipped
        # were not seen (their z from the steps, no measurement, no command)
        if steps:
            k_new = min(num.k // self.every, self.cycles - 1)
            for j in range(k, k_new):
                rec.z_cycle[j] = rec.z[j * self.every]
            k = k_new
        if self._compensate:  # the outer-loop compensator acts on the numerical command
            z0 = self.z0
            zad = z0 + self.compensator.command(z - z0, z_meas - z0, self._u_sent) + self._delta[k] + self.kp * e
        else:
            zad = z + self._delta[k] + self.kp * e
        lo, hi = self.z0 - self.command_limit, self.z0 + self.command_limit
        if not lo <= zad <= hi:
            rec.command_clipped += 1
            if zad != zad:  # NaN: hold the last command (or the start) and count it
                zad = self._zad_sent
                rec.faults += 1
            else:
                zad = hi if zad > hi else lo
        rec.z_cycle[k] = z
        rec.z_meas[k] = z_meas
        rec.e_track[k] = e
        rec.z_command[k] = zad
        rec.seen[k] = True
        rec.cycles_done = k + 1
        self._u_sent = zad - self.z0
        self._zad_sent = zad
        return zad

    def end_trial_steps(self) -> Generator[None, None, TrialRecord]:
        """:meth:`end_trial` as a closing in parts (one here: one axis to learn)."""
        return at_once(self.end_trial)()

    def end_trial(self) -> TrialRecord:
        """Close the trial and learn from it (Eq. 1). Returns the trial's record."""
        rec = self.record
        self._open = False
        self.trial += 1
        self._compensator_was_settling = self.compensator.settling
        self.compensator.end_trial()
        if self.learnable(rec):
            if self.tuner is not None and self.tuner.identified is None:
                self._design(rec)  # before the error is formed: the tuner chooses what it is
            e = self.learning_error(rec)
            if self.tuner is None or self._tune(rec, e):
                self.ilc.update(e)
        return rec

    def _design(self, rec: TrialRecord) -> None:
        """``ilc.tuning = "auto"``, the first trial it can learn from: identify, and apply the design."""
        tuner = self.tuner
        assert tuner is not None
        tuner.design(self.trial, identify(rec, self.scenario.static_interface_force_n, self.dt))
        self.align = tuner.align
        apply_design(tuner, self.ilc, self.npc)

    def _tune(self, rec: TrialRecord, e: np.ndarray) -> bool:
        """``ilc.tuning = "auto"``: hold or roll back a growing error. Returns whether to learn from this trial."""
        assert self.tuner is not None
        e_rms = float(np.sqrt(np.mean(e * e)) / np.max(np.abs(rec.z_cycle)))
        return judge_trial(self.tuner, self.ilc, self.trial, e_rms, rec.delta_ilc, not self._compensator_was_settling)

    def learning_error(self, rec: TrialRecord) -> np.ndarray:
        """What Eq. 1 learns from: ``e_track``, or with ``ilc.align`` the error re-aligned by
        the measurement-side delay (:mod:`rthshil.alignment`), whose estimate is kept in
        :attr:`measurement_delay_s` (the mean over the trials estimated so far)."""
        e, delay = learning_error(rec, self.align, self.scenario.ilc.measurement_delay_s, self._delay_estimates,
                                  self.scenario.static_interface_force_n, self.dt)
        if delay is not None:
            self.measurement_delay_s = delay
        return e

    def within(self, limit: float) -> bool:
        """The numerical interface within ``z0`` +- ``limit`` (m); False once it is NaN."""
        return abs(self.numerical.z - self.z0) < limit

    def learnable(self, rec: TrialRecord) -> bool:
        """A trial Eq. 1 may learn from: complete, every tracking error the PC saw finite and within
        the command bound (a 1e305 m error is finite, and still no measurement of a robot)."""
        e = rec.e_track[rec.seen_cycles()]
        return rec.cycles_done == self.cycles and bool(np.all(np.abs(e) <= self.command_limit))

    def abort_trial(self) -> TrialRecord:
        """Close the trial without learning from it (link lost, diverged, spoiled by the host)."""
        self._open = False
        self.trial += 1
        return self.record
