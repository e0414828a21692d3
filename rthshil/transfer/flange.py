"""A multi-axis specimen hung from a flange's whole pose (pure, one call per 1 ms step).

:class:`FlangeLoad` is what the multi-axis virtual plant (:mod:`rthshil.transfer.multiplant`) and
the emulator's cell (:mod:`rsi_emulator.cell`) put under the robot: each of the scenario's axes is
the flange's offset on that axis from its start (translations in m, the turn A, B, C in rad), its
velocity the flange's (:meth:`~rthshil.transfer.plant.CartesianMotion.velocities`), and the specimen (:mod:`rthshil.model.specimen3d`)
answers with its force on every axis. It also keeps the flange's largest actual offset on each of
its six axes (the turn from the flange's real orientation), so that a run can say how still the
axes it does not command stayed.
"""

from __future__ import annotations

import numpy as np

from ..model.axes import AXES
from ..model.multiscenario import MultiAxisScenario
from ..model.specimen3d import make_multi_specimen
from .plant import CartesianMotion


class FlangeLoad:
    def __init__(self, scenario: MultiAxisScenario, dt: float):
        self.axes = scenario.axes
        self.dt = dt
        self.specimen = make_multi_specimen(scenario)
        self.start = scenario.z0.copy()
        self.index = [AXES.index(a) for a in scenario.axes]
        self.reset()

    def reset(self) -> None:
        self.specimen.reset(self.start)
        self.max_offset = np.zeros(6)  # m, m, m, rad, rad, rad

    @property
    def force(self) -> np.ndarray:
        return self.specimen.force

    def step(self, motion: CartesianMotion) -> np.ndarray:
        """The specimen over the step the flange just made; its force per axis at the step's end."""
        pose = np.array(motion.positions())
        pose[3:] = motion.actual_turn()
        np.maximum(self.max_offset, np.abs(pose), out=self.max_offset)
        return self.specimen.step(self.dt, self.start + pose[self.index], motion.velocities()[self.index])
