"""The multirate hybrid step over several interface axes (pure: no clock, no sockets).

:class:`MultiAxisLoop` is :class:`~rthshil.control.hybrid.HybridLoop` with the interface in n of
the flange's axes (a :class:`~rthshil.model.multiscenario.MultiAxisScenario`): the numerical
substructure couples them (:class:`~rthshil.model.multinumerical.MultiNumericalSubstructure`),
every axis has its own controllers, the same objects the one-axis loop runs:

* the NPC (Eq. 2) per axis, each with its own passivity observer (its own power filters on that
  axis' velocity and force), stepped at 1 kHz;
* the ILC (Eq. 1) per axis, each with its own ``Lp`` and ``Q`` (``[axis.NAME]``); with
  ``ilc_coupling = "mimo"`` the error it learns from is first taken through the inverse of the
  identified coupled loop (:class:`~rthshil.control.mimo.MimoLearning`);
* the task-space P and the delay compensator (``[compensator]``) per axis.

Per cycle: ``zad_i = z_i + dILC_i + Kp (z_i - z'meas_i)`` (or the compensator's command for
``z_i``), each axis bounded to its start +- ``command_limit`` (m on translations, rad on
rotations). One call of :meth:`cycle` per command cycle with the measured positions and the
force samples (one vector per integrator step) that arrived since the last one.
"""

from __future__ import annotations

import math
from typing import Generator, Iterator

import numpy as np

from ..base.config import ConfigError
from ..model.axes import is_rotation
from ..model.multinumerical import interface_receptance, make_multi_numerical
from ..model.multiscenario import MultiAxisScenario
from .alignment import learning_error
from .compensators import NoCompensation, make_compensator
from .ilc import IterativeLearningController
from .ilcauto import AutoTuner, apply_design, identify, judge_trial
from .mimo import MimoLearning
from .multirecord import MultiAxisRecord, axis_record
from .npc import PassivityBank
from .parts import run_parts

DEFAULT_LIMITS = {"translation": 0.1, "rotation": math.radians(10.0)}


class MultiAxisLoop:
    """The numerical substructure, the NPC, ILC and P of every axis, stepped cycle by cycle."""

    def __init__(self, scenario: MultiAxisScenario, command_limit_m: float = DEFAULT_LIMITS["translation"],
                 command_limit_rad: float = DEFAULT_LIMITS["rotation"], method: str | None = None):
        self.scenario = scenario
        self.axes = scenario.axes
        self.n = scenario.n
        self.numerical = make_multi_numerical(scenario, method)
        self.dt = scenario.solver.dt_s
        self.every = scenario.solver.command_every
        period = scenario.solver.command_period_s
        self.cycles = scenario.trial_cycles + 1
        self.npc = PassivityBank([scenario.axis_npc(a) for a in self.axes], self.dt)
        self.ilc = [IterativeLearningController(scenario.axis_ilc(a), self.cycles, period) for a in self.axes]
        self.compensators = [make_compensator(scenario.compensator, period) for _ in self.axes]
        self._compensate = not isinstance(self.compensators[0], NoCompensation)
        self.mimo = MimoLearning(scenario, self.cycles) if scenario.ilc_coupling == "mimo" else None
        # ilc.tuning = "auto": the self-tuning ILC on each axis (rthshil.control.ilcauto), the
        # axis' own receptance and specimen; alignment per axis as its tuner chooses
        self.tuners = self._tuners(scenario, period) if scenario.ilc.tuning == "auto" and scenario.ilc.enabled else None
        self.align = [scenario.axis_ilc(a).align for a in self.axes]
        self.measurement_delay_s = [scenario.axis_ilc(a).measurement_delay_s for a in self.axes]
        self._delay_estimates: list[list[float]] = [[] for _ in self.axes]
        self.kp = scenario.kp
        self.limit = np.array([command_limit_rad if is_rotation(a) else command_limit_m for a in self.axes])
        self.z0 = scenario.z0.copy()
        self.force_static = scenario.static_interface_force_n
        self._z0 = self.z0.tolist()  # the per-cycle arithmetic runs in floats
        self._lo, self._hi = (self.z0 - self.limit).tolist(), (self.z0 + self.limit).tolist()
        self.trial = 0
        self._open = False
        self._unwritten: tuple | None = None  # the last cycle's record rows, until write_record()
        self._advanced: tuple | None = None  # the next cycle's steps, integrated ahead (advance())
        # advances a cycle took whole, took in part (its forces differed from a step on), integrated
        # again from the first step, and undone (no cycle came)
        self.ahead_counts = {"taken": 0, "partly": 0, "redone": 0, "undone": 0}
        self._observes = len(self.numerical.observed) > 0
        self.record = self._new_record()

    def _tuners(self, scenario: MultiAxisScenario, period: float) -> list[AutoTuner]:
        if scenario.ilc_coupling == "mimo":
            raise ConfigError("ilc.tuning = 'auto' tunes each axis on its own: not with ilc_coupling = 'mimo'")
        sp = scenario.specimen
        if sp.model == "coupled":
            assert sp.coupled is not None
            k, _, m = sp.coupled.matrices()
            specimen = [(float(m[j, j]), float(k[j, j])) for j in range(self.n)]
        else:
            specimen = [(sp.contact.mass_kg, sp.contact.stiffness_n_per_m)] * self.n
        tuners = []
        for j, a in enumerate(self.axes):
            t = AutoTuner(scenario.axis_ilc(a), period, scenario.kp, specimen_mass_kg=specimen[j][0],
                          specimen_stiffness_n_per_m=specimen[j][1], npc_t_lp_s=scenario.axis_npc(a).t_lp_s)
            t.receptance = interface_receptance(scenario, t.frequencies())[:, j, j]
            tuners.append(t)
        return tuners

    def _new_record(self) -> MultiAxisRecord:
        s, c, n = self.scenario.trial_steps, self.cycles, self.n
        # the step arrays are views of one block (z, z', F', Fd, F'ad per step), the cycle arrays of
        # another (z, z'meas, e_track, zad per cycle): one write per cycle fills them
        steps = np.zeros((s, 5, n))
        cycles = np.full((c, 4, n), np.nan)
        cycles[:, 0] = 0.0
        self._steps_flat, self._cycles_flat = steps.reshape(-1), cycles.reshape(-1)  # views
        delta = np.column_stack([i.delta for i in self.ilc])
        return MultiAxisRecord(self.axes, np.arange(s) * self.dt, steps[:, 0], steps[:, 1], steps[:, 2], steps[:, 3],
                               steps[:, 4], np.arange(c) * self.scenario.solver.command_period_s, cycles[:, 0],
                               cycles[:, 1], cycles[:, 2], cycles[:, 3], delta, self.z0.copy(),
                               self.force_static.copy(), self.every,
                               observed=np.zeros((c, len(self.numerical.observed))))

    @property
    def open(self) -> bool:
        return self._open

    @property
    def finished(self) -> bool:
        return self.record.cycles_done >= self.cycles

    def start_trial(self, z_meas: np.ndarray | None = None) -> None:
        """Reset the substructure and the controllers; ``z_meas``: where the robot is seen at the
        start (default ``z0``)."""
        self._undo()
        self.numerical.reset()
        self.npc.reset()
        for comp in self.compensators:
            comp.reset()
        self.write_record()  # the last trial's last cycle, if nobody asked for it since
        self.record = self._new_record()
        self._zmeas_prev = (self.z0 if z_meas is None else np.asarray(z_meas, dtype=float)).tolist()
        self._zdot_meas = [0.0] * self.n
        self._u_sent = [0.0] * self.n
        self._zad_sent = self._z0
        self._force_ad = self.force_static.tolist()
        self._z_now = self._z0  # the interface's position after the last cycle, as floats
        self._delta = self.record.delta_ilc.tolist()  # dILC per cycle as floats
        self._open = True

    def advance(self, forces: list) -> None:
        """Integrate the next cycle's steps over ``forces`` (lists of floats, one per step) before
        its measurement comes: the server does it while it waits for the robot's datagram, so that
        only the command is left when it comes. :meth:`cycle` takes these steps as far as its own
        forces are the same, the same arithmetic in the same order (bit for bit), goes back to the
        state before the first that differs and integrates its own from there. An advance that no
        cycle takes is undone by the next advance, the trial's end or its start."""
        self._undo()
        if not self._open or self.record.cycles_done == 0 or self.record.cycles_done >= self.cycles:
            return  # the first cycle integrates nothing; after the last there is nothing to integrate
        saves: list[tuple] = []  # the state before each step
        i0 = self.record.steps_done
        i, flat, f_ad = self._integrate(forces, self._force_ad, i0, [], saves)
        if saves:  # none at the trial's last step
            self._advanced = (list(forces), saves, i, flat, f_ad)

    def _undo(self) -> None:
        if self._advanced is not None:
            self._back_to(self._advanced[1][0])
            self._advanced = None
            self.ahead_counts["undone"] += 1

    def _back_to(self, save: tuple) -> None:
        self.numerical.restore(save[0])
        self.npc.restore(save[1])

    def _integrate(self, forces, f_ad: list[float], i: int, flat: list[float],
                   saves: list[tuple] | None = None) -> tuple[int, list[float], list[float]]:
        """The steps over ``forces`` from the state now, from step ``i`` with the last F'ad
        ``f_ad``: (the step after the last, ``flat`` with the steps' record rows added, the last
        F'ad). The record is not touched. ``saves``: the state before each step is added to it
        (substructure, observers, F'ad, the length of ``flat``)."""
        num, npc = self.numerical, self.npc
        zdm = self._zdot_meas
        # per step in floats (a few axes: numpy's per-call cost would be most of it); the record's
        # rows (z, z', F', Fd, F'ad per step) go into one flat list, written once per cycle
        last = len(self.record.t_step)
        for f in forces:
            if num.k >= last:
                break  # a late final cycle: no steps beyond the trial
            if not isinstance(f, list):
                f = f.tolist() if isinstance(f, np.ndarray) else list(f)
            if saves is not None:
                saves.append((num.save(), npc.save(), f_ad, len(flat)))
            z, zdot = num.values()
            fd, f_ad = npc.step(zdot, zdm, f, f_ad)
            flat += z
            flat += zdot
            flat += f
            flat += fd
            flat += f_ad
            num.step(f_ad)
            i += 1
        return i, flat, f_ad

    def _steps(self, forces) -> tuple[int, int, list[float], list[float]]:
        """The cycle's steps: those integrated ahead as far as their forces are ``forces``', the
        rest now. (first step, step after the last, their record rows, the last F'ad)."""
        adv, i0 = self._advanced, self.record.steps_done
        if adv is None:
            return (i0, *self._integrate(forces, self._force_ad, i0, []))
        self._advanced = None
        ahead, saves, i, flat, f_ad = adv
        j = min(_same_prefix(ahead, forces), len(saves))
        counts = self.ahead_counts
        if j == len(saves):  # every step integrated ahead is the cycle's
            counts["taken" if j == len(forces) else "partly"] += 1
        else:
            counts["partly" if j else "redone"] += 1
            save = saves[j]
            self._back_to(save)
            i, flat, f_ad = i0 + j, flat[: save[3]], save[2]
        if j < len(forces):
            i, flat, f_ad = self._integrate(forces[j:], f_ad, i, flat)
        return i0, i, flat, f_ad

    def cycle(self, z_meas: np.ndarray, forces) -> np.ndarray:
        """One command cycle: integrate over ``forces`` (one vector per step), return zad per axis."""
        if not self._open:
            raise RuntimeError("start_trial() first")
        self.write_record()  # the last cycle's rows, if nobody asked for them since
        rec = self.record
        k = rec.cycles_done
        if k >= self.cycles:
            raise RuntimeError("the trial is over: end_trial() and start_trial()")
        zm = z_meas.tolist() if isinstance(z_meas, np.ndarray) else [float(v) for v in z_meas]
        num = self.numerical
        i0, i, flat, f_ad = self._steps(forces)
        steps = i - i0
        rec.steps_done = i
        self._force_ad = f_ad
        if steps:
            span = steps * self.dt
            self._zdot_meas = [(a - b) / span for a, b in zip(zm, self._zmeas_prev)]
            k_new = min(num.k // self.every, self.cycles - 1)
            if k_new > k:  # cycles a catch-up skipped: their z from the steps, written now
                self._write_steps(i0, i, flat)
                flat = []
            for j in range(k, k_new):
                rec.z_cycle[j] = rec.z[j * self.every]
                rec.observed[j] = np.nan
            k = k_new
        self._zmeas_prev = zm
        z, _ = num.values()
        self._z_now = z
        e = [a - b for a, b in zip(z, zm)]
        delta = self._delta[k]
        if self._compensate:
            z0 = self._z0
            target = [z0[j] + c.command(z[j] - z0[j], zm[j] - z0[j], self._u_sent[j])
                      for j, c in enumerate(self.compensators)]
        else:
            target = z
        kp = self.kp
        zad = [t + d + kp * ee for t, d, ee in zip(target, delta, e)]
        lo, hi = self._lo, self._hi
        if not all(a <= x <= b for a, x, b in zip(lo, zad, hi)):  # out of bounds, or NaN
            rec.command_clipped += 1
            if not all(math.isfinite(x) for x in zad):  # hold the last command on that axis and count it
                rec.faults += 1
                zad = [x if math.isfinite(x) else held for x, held in zip(zad, self._zad_sent)]
            zad = [min(max(x, a), b) for a, x, b in zip(lo, zad, hi)]
        # the record's rows are written after the reply (write_record): the command goes out first
        self._unwritten = (i0, i, flat, k, z + zm + e + zad)
        if self._observes:
            rec.observed[k] = num.observed
        rec.cycles_done = k + 1
        self._u_sent = [x - a for x, a in zip(zad, self._z0)]
        self._zad_sent = zad
        return np.array(zad)

    def write_record(self) -> None:
        """Write the last cycle's rows into the record (its steps' z, z', F', Fd, F'ad and the
        cycle's z, z'meas, e, zad). :meth:`cycle` leaves them to this so that the command goes
        out before them; whoever reads the record runs it first (the next cycle, the trial's end,
        the server's record row after its reply)."""
        pending = self._unwritten
        if pending is not None:
            self._unwritten = None
            i0, i, flat, k, cycle_row = pending
            self._write_steps(i0, i, flat)
            w = 4 * self.n
            self._cycles_flat[k * w:(k + 1) * w] = cycle_row

    def _write_steps(self, i0: int, i: int, flat: list[float]) -> None:
        if flat:
            w = 5 * self.n
            self._steps_flat[i0 * w:i * w] = flat

    def within(self, limit: float) -> bool:
        """The numerical interface within ``z0`` +- ``limit`` (m or rad) on every axis; False once
        one is NaN."""
        return all(abs(a - b) < limit for a, b in zip(self._z_now, self._z0))

    def learnable(self, rec: MultiAxisRecord) -> bool:
        """Complete, and every tracking error finite and within the command bound."""
        e = rec.e_track[: rec.cycles_done]
        return rec.cycles_done == self.cycles and bool(np.all(np.abs(e) <= self.limit))

    def end_trial(self) -> MultiAxisRecord:
        """Close the trial and learn from it (Eq. 1 per axis, or through the coupling)."""
        return run_parts(self.end_trial_steps())

    def end_trial_steps(self) -> Generator[None, None, MultiAxisRecord]:
        """:meth:`end_trial` in parts: the close, then each axis' learning (the coupled learning's
        error a part before them), for a caller that runs one part between two of the robot's
        cycles (:meth:`~rthshil.control.trials.TrialDriver.finish_part`)."""
        self._undo()
        self.write_record()
        rec = self.record
        self._open = False
        self.trial += 1
        self._compensator_was_settling = any(c.settling for c in self.compensators)
        for comp in self.compensators:
            comp.end_trial()
        if self.learnable(rec):
            if self.tuners is not None:
                yield from self._learn_self_tuned(rec)
                return rec
            e = rec.e_track[: rec.cycles_done]
            if self.mimo is not None:
                yield
                e = self.mimo.learning_error(rec)
            for j, ilc in enumerate(self.ilc):
                yield
                ilc.update(e[:, j])
        return rec

    def _learn_self_tuned(self, rec: MultiAxisRecord) -> Iterator[None]:
        """Eq. 1 on each axis through its self-tuning ILC: identified and designed from the first
        trial it can learn from, a growing error held or rolled back (as the one-axis loop does);
        one axis per part."""
        assert self.tuners is not None
        comparable = not self._compensator_was_settling
        for j, (tuner, ilc) in enumerate(zip(self.tuners, self.ilc)):
            yield
            view = axis_record(rec, j)
            static = float(self.force_static[j])
            if tuner.identified is None:
                tuner.design(self.trial, identify(view, static, self.dt))
                self.align[j] = tuner.align
                apply_design(tuner, ilc, self.npc.axis(j))
            e, delay = learning_error(view, self.align[j], self.measurement_delay_s[j], self._delay_estimates[j],
                                      static, self.dt)
            if delay is not None:
                self.measurement_delay_s[j] = delay
            scale = float(np.max(np.abs(view.z_cycle[: rec.cycles_done])))
            e_rms = float(np.sqrt(np.mean(e * e)) / scale) if scale > 0 else 0.0
            if judge_trial(tuner, ilc, self.trial, e_rms, view.delta_ilc, comparable):
                ilc.update(e)

    def abort_trial(self) -> MultiAxisRecord:
        """Close the trial without learning from it."""
        self._undo()
        self.write_record()
        self._open = False
        self.trial += 1
        return self.record


def _same_prefix(ahead: list, forces) -> int:
    """How many steps from the first have the same force in ``ahead`` (an advance's lists) and
    ``forces`` (the server passes the same objects again: compared by identity first)."""
    if not isinstance(forces, list):
        return 0
    j = 0
    for x, y in zip(ahead, forces):
        if not (x is y or (type(x) is list and type(y) is list and x == y)):
            break
        j += 1
    return j
