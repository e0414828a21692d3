"""``rths`` over several axes: the multi-axis hybrid experiment over RSI (Cartesian corrections).

:class:`MultiAxisRthsTask` is the ``rths`` task (:class:`~rthshil.rsi.rths.RthsTask`: its trial
driver, host-health rules, operator actions and summary) with the interface in the scenario's
axes (:class:`~rthshil.model.multiscenario.MultiAxisScenario`):

* measured: RIst on each axis (X, Y, Z mm; A, B, C deg, as offsets from the first pose seen), in
  SI (m, rad);
* the force of each 1 ms step on each axis from the sensor's six-axis wrench
  (:class:`~rthshil.rsi.axesforces.AxesForceChannel`: tool frame, the tool's weight removed, the
  Base's axes by the reported orientation);
* the correction: ``RKorr`` X, Y, Z (mm) and A, B, C (deg), the scenario's axes from its command,
  every other axis zero. The server bounds each against its limit and what the robot reports.

Every correction an axis needs must be in the Ethernet configuration (:attr:`needs`): the server
refuses to start otherwise.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..control.multiaxis import MultiAxisLoop
from ..control.trials import PHASE_CODES
from ..model.axes import AXES, TO_BOUNDARY
from ..model.multireference import MultiAxisReference
from ..model.multiscenario import MultiAxisScenario
from ..model.period import DEFAULT_PERIOD, CommandPeriod
from ..model.rotations import kuka_abc_deg
from .axesforces import AxesForceChannel
from .forces import ForceSteps
from .forcesource import ForceSource
from .rths import RthsTask
from .settings import ForceChannel, TrialHealth

# how long before the next datagram is due its steps are integrated: after the last step's force
# sample has come (polled 1 to 2 ms before, its reply some 0.3 to 0.6 ms after its poll on the
# emulated lab's loop), before the datagram (on time within tens of microseconds)
AHEAD_S = 0.3e-3
RKORR = {"x": "RKorr.X", "y": "RKorr.Y", "z": "RKorr.Z", "a": "RKorr.A", "b": "RKorr.B", "c": "RKorr.C"}


def at_period(scenario: MultiAxisScenario, period: CommandPeriod) -> MultiAxisScenario:
    """The scenario with its command period the robot's cycle (the integrator keeps its step)."""
    every = CommandPeriod(period.cycle_s, scenario.solver.dt_s).steps
    if every == scenario.solver.command_every:
        return scenario
    return replace(scenario, solver=replace(scenario.solver, command_every=every))


class MultiAxisRthsTask(RthsTask):
    """Trials of the multi-axis loop over RSI, the force on every axis from a six-axis sensor."""

    def __init__(self, scenario: MultiAxisScenario, sensor: ForceSource, trials: int = 20, settle_s: float = 1.0,
                 return_s: float = 2.0, force: ForceChannel = ForceChannel(), command_limit_m: float = 0.05,
                 command_limit_rad: float = math.radians(5.0), period: CommandPeriod = DEFAULT_PERIOD,
                 health: TrialHealth = TrialHealth(), reference: MultiAxisReference | None = None):
        self.space, self.arm = "cartesian", ""
        self.axis = None
        self.needs = tuple(RKORR[a] for a in scenario.axes)
        self.period = period
        self.scenario = at_period(scenario, period)  # type: ignore[assignment]
        self.sensor = sensor
        self.force = force
        self.axes = scenario.axes
        self._pose_index = [AXES.index(a) for a in self.axes]
        self._to_si = [1.0 / TO_BOUNDARY[a] for a in self.axes]  # floats: the per-cycle arithmetic
        self._turns = [(j, i) for j, i in enumerate(self._pose_index) if i >= 3]  # the rotation axes
        self._turn_of: tuple | None = None  # the orientation the turn below is of
        self._turn = [0.0, 0.0, 0.0]
        self.loop = MultiAxisLoop(self.scenario, command_limit_m, command_limit_rad)  # type: ignore[assignment]
        self.channel = AxesForceChannel(self.axes, tuple(self.scenario.static_interface_force_n.tolist()), force)
        forces = ForceSteps(sensor, self.channel, self.scenario.solver.dt_s, period.steps,
                            self.scenario.static_interface_force_n.copy())
        self._campaign(trials, settle_s, return_s, max(command_limit_m, command_limit_rad), health, False, reference,
                       forces)
        self._z0_floats = self.z0.tolist()

    def _measured(self, pose: tuple[float, ...]) -> list[float]:  # type: ignore[override]
        """RIst on the scenario's axes, in SI (m, rad), as floats (the driver's and the loop's
        per-cycle arithmetic is in floats: no numpy call on the hot path). A rotation axis is the turn of the tool's
        orientation since the first pose seen, about the Base's axes (what RKorr A, B, C ask for:
        KUKA's angles of ``R_now R_first^T``), not a difference of RIst's angles, which a start
        pose such as A = -180, C = -180 would flip. The orientations are the force path's
        (:class:`~rthshil.rsi.forces.SensorTurn`, updated from this datagram before), the turn
        worked out once per new one."""
        out = [pose[i] * s for i, s in zip(self._pose_index, self._to_si)]
        if self._turns:
            now = self.forces.turn.now
            if now is not None and now is not self._turn_of:
                self._turn_of = now
                self._turn = [math.radians(v) for v in kuka_abc_deg(now[0] @ now[1].T)]
            for j, i in self._turns:
                out[j] = self._turn[i - 3]
        return out

    ahead_s: float | None = AHEAD_S

    def ahead(self, t_arrival: float) -> None:
        """The next cycle's steps integrated before its datagram (expected at ``t_arrival``)
        over the force samples it will take if it comes then, at the orientation last reported
        (:meth:`~rthshil.rsi.forces.ForceSteps.ahead`,
        :meth:`~rthshil.control.multiaxis.MultiAxisLoop.advance`). The datagram takes them when
        its own samples and orientation are the same, the same arithmetic in the same order; else
        the cycle integrates its own. Only the command is then left between the datagram and its
        reply."""
        driver = self.driver
        if driver.phase == "trial" and driver.wants_forces and self.fault is None:
            driver.advance(self.forces.ahead(1, t_arrival))

    def _no_row(self) -> tuple[float, ...]:
        return (math.nan, 0, -1, *([math.nan] * (5 * len(self.axes))))

    def _idle_row(self) -> tuple[float, ...]:
        return (PHASE_CODES[self.driver.phase], self.driver.trial, -1, *([math.nan] * (5 * len(self.axes))))

    def _correction(self, zad: np.ndarray) -> tuple[float, ...]:  # type: ignore[override]
        """The command per axis (the driver's, an array) as RKorr (mm, deg), the other axes zero."""
        out = [0.0] * 6
        for i, x, x0, s in zip(self._pose_index, zad.tolist(), self._z0_floats, self._to_si):
            out[i] = (x - x0) / s
        return tuple(out)

    def summary(self) -> dict:
        out = super().summary()
        out["axes"] = list(self.axes)
        mimo = self.loop.mimo  # type: ignore[union-attr]
        out["mimo"] = None if mimo is None or mimo.loop is None else mimo.loop.summary()
        # the cycles' steps integrated before their datagram: taken by it, integrated again by it
        # (its force samples or orientation were not those ahead), or undone (no cycle came)
        out["steps_ahead"] = dict(self.loop.ahead_counts)  # type: ignore[union-attr]
        return out
