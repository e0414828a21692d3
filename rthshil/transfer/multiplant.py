"""The simulated transfer system of a multi-axis run: the robot's six axes behind the pre- and
post-processing delays, the multi-axis specimen on its flange (pure, 1 ms per
:meth:`MultiAxisPlant.step`).

The one-axis :class:`~rthshil.transfer.plant.Plant` (its delays per axis, the KR C4's
imperfections) around a :class:`~rthshil.transfer.plant.CartesianMotion`: an arm (``kr16``,
``irb120``) moves its flange's whole pose by inverse kinematics, a 1-D model runs one per axis;
the specimen hangs from the flange (:class:`~rthshil.transfer.flange.FlangeLoad`). The same robot
and specimen as the emulator's cell: a multi-axis ``virtual`` and ``loopback`` differ by the
transport only.
"""

from __future__ import annotations

import numpy as np

from ..model.multiscenario import MultiAxisScenario
from .flange import FlangeLoad
from .plant import CartesianMotion, Plant
from .settings import TransferSettings


class MultiAxisPlant:
    def __init__(self, transfer: TransferSettings, scenario: MultiAxisScenario, command_steps: int | None = None):
        self.dt = dt = scenario.solver.dt_s
        self.motion = CartesianMotion(transfer.actuator, dt, options=transfer.actuator_options,
                                      command_steps=command_steps)
        self.plant = Plant(self.motion, transfer.pre_delay_s, transfer.post_delay_s, dt, None,
                           controller=transfer.controller)
        self.load = FlangeLoad(scenario, dt)
        self.start = self.load.start
        self.index = self.load.index
        self._reference = [0.0] * 6
        self.reset()

    @property
    def limit_violations(self) -> int:
        return self.motion.limit_violations

    @property
    def t(self) -> float:
        return self.plant.t

    def reset(self) -> None:
        self.plant.reset()
        self.load.reset()

    @property
    def force(self) -> np.ndarray:
        return self.load.force

    def command(self, t: float, reference: np.ndarray) -> None:
        """The command per axis (m, rad; the scenario's axes), from time ``t`` on, before the pre-delay."""
        r = self._reference
        for j, i in enumerate(self.index):
            r[i] = float(reference[j] - self.start[j])
        self.plant.command(t, r)

    def step(self) -> np.ndarray:
        """Advance 1 ms; the specimen's force per axis at the new time."""
        self.plant.step()
        return self.load.step(self.motion)

    def measured(self, t: float) -> np.ndarray:
        """The post-delayed flange position on the scenario's axes (m, rad)."""
        m = self.plant.measured(t)
        return self.start + np.array([m[i] for i in self.index])
