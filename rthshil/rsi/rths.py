"""``rths``: the hybrid experiment over RSI, trial after trial, the force from a sensor.

The core's :class:`~rthshil.control.trials.TrialDriver` (the same as the virtual experiment's)
runs per trial ``settle`` (zero correction, the robot at rest at the start pose), ``trial`` (one
period of the scenario through the hybrid loop, the robot's Z at the trial's first cycle taken as
the start, the force of each 1 ms step from the sensor's sample of that instant,
:mod:`rthshil.rsi.forces`), ``return`` (the correction ramped back to zero; Eq. 1 was applied at
the trial's end), then the next trial, and ``done`` (zero correction). The command period is the
robot's cycle (:class:`~rthshil.model.period.CommandPeriod`): 4 integrator steps per datagram at
4 ms, 12 at 12 ms.

With ``touch_off`` the campaign starts with the touch-off (:mod:`rthshil.control.touchoff`): the
robot probes, slowly and bounded, for the specimen's contact, and every trial then runs from the
corrected start; a refused touch-off is the task's fault, and the robot stays where it stopped.
With a ``reference`` every trial reports its fidelity against it (:mod:`rthshil.control.fidelity`).

A trial starts only when the sensor delivers. A trial the host spoils (a force sample older than
``fault_after_s``; more of its cycles late or missed, or of its force samples stale, than
:class:`~rthshil.rsi.settings.TrialHealth` allows) is aborted, never learned from, and run again,
up to ``max_repeats`` times in a campaign; one more, and the task faults and the robot is
stopped (a dead or failing sensor, a host that cannot keep up).
"""

from __future__ import annotations

import logging
from dataclasses import asdict
from typing import Sequence

from ..control.hybrid import HybridLoop
from ..control.touchoff import describe
from ..control.trials import PHASE_CODES, TrialDriver, TrialResult
from ..model.period import DEFAULT_PERIOD, CommandPeriod
from ..model.reference import ReferenceSolution
from ..model.scenario import Scenario, at_command_period
from ..protocol.codec import RobMessage
from .axis import AxisCorrection
from .forces import ForceSteps
from .forcesource import ForceSource, sensor_status
from .settings import JOINTS, ForceChannel, TrialHealth
from .tasks import NAN, NO_ROW, ZERO, Progress

log = logging.getLogger("rthshil.task")


class RthsTask:
    """The hybrid experiment over RSI: trials of ILC + NPC + P, force from a sensor driver.

    ``sensor`` is a :class:`~rthshil.rsi.forcesource.ForceSource` (an :class:`ftsensor.FTSensor`).
    ``period`` is the robot's cycle, which sets the command period of the scenario. With
    ``space = "axis"`` the interface's Z command becomes joint offsets on the PC (AK).
    """

    name = "rths"
    needs: tuple[str, ...] = ("RKorr.Z",)  # the interface moves along the Base frame's Z
    AXIS_NEEDS = tuple(f"AK.{a}" for a in JOINTS)

    def __init__(self, scenario: Scenario, sensor: ForceSource, trials: int = 20, settle_s: float = 1.0,
                 return_s: float = 2.0, force: ForceChannel = ForceChannel(), command_limit_m: float = 0.05,
                 period: CommandPeriod = DEFAULT_PERIOD, space: str = "cartesian", arm: str = "kr16",
                 health: TrialHealth = TrialHealth(), touch_off: bool = False,
                 reference: ReferenceSolution | None = None):
        if space not in ("cartesian", "axis"):
            raise ValueError(f"correction space must be cartesian or axis, got {space!r}")
        self.space, self.arm = space, arm
        if space == "axis":
            self.needs = self.AXIS_NEEDS
        self.axis = AxisCorrection(arm) if space == "axis" else None
        self.period = period
        self.scenario = at_command_period(scenario, period)
        self.sensor = sensor
        self.force = force
        self.loop = HybridLoop(self.scenario, command_limit_m=command_limit_m)
        forces = ForceSteps(sensor, force, self.scenario.solver.dt_s, period.steps,
                            self.scenario.static_interface_force_n)
        self._campaign(trials, settle_s, return_s, command_limit_m, health, touch_off, reference, forces)

    def _campaign(self, trials: int, settle_s: float, return_s: float, divergence_limit: float,
                  health: TrialHealth, touch_off: bool, reference, forces: ForceSteps) -> None:
        """The trial driver around :attr:`loop`, the force steps and the host-health rules."""
        period = self.period
        self.driver = TrialDriver(self.loop, trials, settle_cycles=period.cycles(settle_s),
                                  return_cycles=period.cycles(return_s), divergence_limit_m=divergence_limit,
                                  reference=reference, touch_off=touch_off)
        self.dt = self.scenario.solver.dt_s
        self.z0 = self.loop.z0
        self.fault: str | None = None
        self.forces = forces
        self._row: tuple[float, ...] | None = self._no_row()
        self.spoiled_trials = 0  # trials the host spoiled (a stale sensor, a starved host): against max_repeats
        self.health = health
        steps = self.scenario.trial_steps
        self._late_limit = health.max_late_share * self.scenario.trial_cycles  # cycles
        self._stale_limit = health.max_stale_force_share * steps  # steps
        self._late = 0  # cycles late or missed in the present trial
        self._late_run = 0  # of them in a row, up to now
        self._trial_dicts: list[dict] = []  # the closed trials' results as the summary gives them, made once each
        self.repeats_by_cause: dict[str, int] = {}

    def _spoil(self, reason: str, cause: str) -> None:
        """Abort the trial the host spoiled and run it again; past ``max_repeats``, a fault."""
        driver = self.driver
        self.repeats_by_cause[cause] = self.repeats_by_cause.get(cause, 0) + 1
        if self.spoiled_trials >= self.force.max_repeats:
            self.fault = f"{reason} (trial {driver.trial}; {self.spoiled_trials} trials repeated already)"
            driver.abort_trial(reason)
            driver.stop()
        else:
            self.spoiled_trials += 1
            log.warning("trial %d spoiled: %s; aborted, not learned from, run again", driver.trial, reason)
            driver.abort_trial(reason, repeat=True)

    # -- an operator's actions (from the monitor, on the housekeeping side) ----------------------
    def operator_abort(self) -> tuple[bool, str]:
        """Abort the present trial: not learned from, the robot returns to the start, the trial
        is run again."""
        driver = self.driver
        if driver.phase != "trial":
            return False, f"no trial running (phase {driver.phase}): nothing to abort"
        n = driver.trial
        driver.abort_trial("aborted by the operator", repeat=True)
        return True, f"trial {n} aborted, not learned from; it runs again after the return"

    def operator_stop(self) -> None:
        """The operator stopped the robot: a trial running is aborted (not learned from), and the
        campaign ends there."""
        self.driver.abort_trial("stopped by the operator")
        self.driver.stop()

    def operator_hold(self, held: bool) -> tuple[bool, str]:
        """Hold the campaign before its next trial (a trial running ends first), or release it."""
        self.driver.held = held
        if held:
            return True, ("held: the next trial waits at the start pose until released"
                          + (f" (trial {self.driver.trial} runs to its end first)" if self.phase == "trial" else ""))
        return True, "released: the next trial starts after its settle"

    # -- what the server and the monitor read ------------------------------------------------------
    @property
    def phase(self) -> str:
        return self.driver.phase

    @property
    def finished(self) -> bool:
        return self.driver.finished

    @property
    def results(self) -> Sequence[TrialResult]:
        return self.driver.results

    @property
    def results_made(self) -> Sequence[TrialResult]:
        return self.driver.results_made

    def progress(self) -> Progress:
        d = self.driver
        return Progress(d.phase, d.trial, d.trials, self.loop.cycles, d.held, d.invalid_force_samples)

    def sensor_status(self) -> dict[str, float]:
        return sensor_status(self.sensor)

    # -- the cycle ---------------------------------------------------------------------------------
    def _starved(self, late: int, cycles: int) -> str | None:
        """Why the host spoiled the trial running (:class:`~rthshil.rsi.settings.TrialHealth`), or None."""
        if self.loop.record.cycles_done <= 1:
            self._late = self._late_run = 0  # a new trial
        lost = late + cycles - 1
        self._late += lost
        self._late_run = self._late_run + lost if lost else 0
        cycles_run = self.scenario.trial_cycles
        if self._late > self._late_limit:
            return (f"the host starved the trial: {self._late} of its {cycles_run} cycles late or missed "
                    f"(more than {self.health.max_late_share:.1%})")
        period = self.scenario.solver.command_period_s
        if self._late_run * period > self.health.max_late_run_s:
            return (f"the host stalled the trial: {self._late_run} cycles in a row late or missed "
                    f"(more than {self.health.max_late_run_s * 1e3:.0f} ms)")
        stale = self.driver.invalid_force_samples
        if stale > self._stale_limit:
            return (f"the host starved the trial: {stale} of its {self.scenario.trial_steps} force samples stale "
                    f"(more than {self.health.max_stale_force_share:.1%})")
        return None

    def on_cycle(self, msg: RobMessage, t_robot: float, cycles: int, t_arrival: float,
                 late: int = 0) -> tuple[float, ...]:
        pose = msg.pose("RIst")
        driver = self.driver
        if pose is None:
            self.fault = "the robot sends no RIst: the rths task needs the actual pose"
            return self._hold()
        if self.axis is not None and not self.axis.started:
            fault = self.axis.start(msg)
            if fault is not None:
                self.fault = fault
                return ZERO
        self.forces.turn.update(pose)  # a channel with a tool: the sensor's orientation, from RIst A, B, C
        forces: Sequence[float] = ()
        if driver.wants_forces:
            forces, invalid = self.forces.samples(cycles, t_arrival)
            if invalid:
                driver.count_invalid_forces(invalid)
        # a trial (and the touch-off) starts when the sensor delivers
        ready = self.forces.ready(t_arrival) if driver.phase in ("settle", "touch-off") else True
        spoiled, cause = self.forces.spoiled, "sensor"
        if spoiled is not None:
            self.forces.spoiled = None
            if driver.phase == "touch-off":  # no force, no probe: it stops where it is
                self.fault = f"touch-off stopped: {spoiled}"
                driver.stop()
                return self._hold()
        elif driver.phase == "trial":
            spoiled, cause = self._starved(late, cycles), "starved"
        if spoiled is not None:
            self._spoil(spoiled, cause)
            self._row = self._idle_row()
            return self._hold()
        probing = driver.phase == "touch-off"
        zad = driver.cycle(self._measured(pose), forces, cycles, ready)
        if probing and driver.phase != "touch-off" and driver.touch_off is not None:
            log.info(describe(driver.touch_off.summary()))
        if driver.fault is not None and self.fault is None:  # a touch-off refused
            self.fault = driver.fault
        self._row = None  # made when it is asked for: after the reply (the server records it then)
        return self._correction(zad)

    def _measured(self, pose: tuple[float, ...]) -> float:
        """The interface's measured position from RIst (mm): its Z, in m."""
        return pose[2] * 1e-3

    def _no_row(self) -> tuple[float, ...]:
        """The record row before the first cycle (no phase yet)."""
        return NO_ROW

    def _idle_row(self) -> tuple[float, ...]:
        """The record row of a cycle outside a trial (its physics columns NaN)."""
        return (PHASE_CODES[self.driver.phase], self.driver.trial, -1, NAN, NAN, NAN, NAN, NAN)

    def _hold(self) -> tuple[float, ...]:
        return self._correction(self.driver.command)

    def _correction(self, zad: float) -> tuple[float, ...]:
        """The command zad (m) as the reply's correction: RKorr Z (mm), or AK A1..A6 (deg)."""
        dz = zad - self.z0
        if self.axis is not None:
            offsets, fault = self.axis.offsets_deg(dz)
            if fault is not None:
                self.fault = fault
            return offsets
        return (0.0, 0.0, dz * 1e3, 0.0, 0.0, 0.0)

    def record_row(self) -> tuple[float, ...]:
        """This cycle's record row (:class:`~rthshil.control.trials.TrialDriver.row`, or the idle
        row outside a trial)."""
        if self._row is None:
            row = self.driver.row
            self._row = row if row is not None else self._idle_row()
        return self._row

    def after_reply(self) -> None:
        """A trial that ended is closed in parts, one after each reply: its learning axis by axis,
        then its result (:meth:`~rthshil.control.trials.TrialDriver.finish_part`)."""
        self.driver.finish_part()

    ahead_s: float | None = None  # the one-axis cycle integrates at its datagram (MultiAxisRthsTask works ahead)

    def ahead(self, t_arrival: float) -> None:
        pass

    def on_rejected_measurement(self, reason: str) -> None:
        """A trial with a rejected measurement is not learned from: it is repeated."""
        self.driver.taint(f"rejected measurement ({reason})")

    def on_link_lost(self) -> None:
        if self.phase == "trial":
            self.fault = f"link lost in trial {self.driver.trial}: trial aborted, not learned from"
            self.driver.abort_trial("link lost")
            self.driver.stop()

    def summary(self) -> dict:
        return {"task": self.name, "phase": self.phase, "command_period_s": self.scenario.solver.command_period_s,
                "fault": self.fault, "repeated_trials": self.driver.repeats, "held": self.driver.held,
                "repeated_by_cause": dict(self.repeats_by_cause), "health": asdict(self.health),
                "force_age_us": self.forces.age.percentiles((50, 99, 99.9, 99.99)),
                "touch_off": None if self.driver.touch_off is None else self.driver.touch_off.summary(),
                "trials": self._closed_trials()}

    def _closed_trials(self) -> list[dict]:
        """The trials closed so far, as dicts, each made once. While the campaign runs not
        :attr:`results`: the runner asks for the summary once a second, and that would close a
        trial that is closing in parts all at once, on the loop, between two of the robot's
        datagrams (3 ms in a 3-D run), and making every trial's dict again each second grew with
        the campaign. Once it is done (or stopped, or faulted) every trial is closed first."""
        d = self.driver
        made = d.results if d.finished or self.fault is not None else d.results_made
        done = self._trial_dicts
        done.extend(r.as_dict() for r in made[len(done):])
        return [dict(t) for t in done]  # copies: a reader that adds to one does not change the next summary
