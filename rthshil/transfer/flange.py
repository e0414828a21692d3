"""A multi-axis specimen hung from a flange's whole pose (pure, one call per 1 ms step).

:class:`FlangeLoad` is what the multi-axis virtual plant (:mod:`rthshil.transfer.multiplant`) and
the emulator's cell (:mod:`rsi_emulator.cell`) put under the robot: each of the scenario's axes is
the flange's offset on that axis from its start (translations in m, the turn A, B, C in rad), its
velocity the flange's (:meth:`~rthshil.transfer.plant.CartesianMotion.velocities`), and the specimen (:mod:`rthshil.model.specimen3d`)
answers with its force on every axis. It also keeps the flange's largest actual offset on each of
its six axes (the turn from the flange's real orientation, every :data:`TURN_EVERY` steps), so that a
run can say how still the axes it does not command stayed.
"""

from __future__ import annotations

import numpy as np

from ..model.axes import AXES
from ..model.multiscenario import MultiAxisScenario
from ..model.specimen3d import make_multi_specimen
from .plant import CartesianMotion

TURN_EVERY = 4  # steps between looks at the flange's actual turn (for how still the other axes stayed)


class FlangeLoad:
    def __init__(self, scenario: MultiAxisScenario, dt: float):
        self.axes = scenario.axes
        self.dt = dt
        self.specimen = make_multi_specimen(scenario)
        self.start = scenario.z0.copy()
        self.index = [AXES.index(a) for a in scenario.axes]
        self._start = self.start.tolist()
        self.reset()

    def reset(self) -> None:
        self.specimen.reset(self.start)
        self._max = [0.0] * 6  # m, m, m, rad, rad, rad (floats: updated every 1 ms step)
        self._k = 0

    @property
    def max_offset(self) -> np.ndarray:
        """The flange's largest actual offset from its start on each of its six axes (m, m, m,
        rad, rad, rad)."""
        return np.array(self._max)

    @property
    def force(self) -> np.ndarray:
        return self.specimen.force

    def step(self, motion: CartesianMotion) -> np.ndarray:
        """The specimen over the step the flange just made; its force per axis at the step's end."""
        pose = motion.positions()
        velocity = motion.velocities()
        mx = self._max
        for i in range(3):
            v = abs(pose[i])
            if v > mx[i]:
                mx[i] = v
        if self._k % TURN_EVERY == 0:  # the actual turn (an inverse of KUKA's angles): every few steps
            for i, v in enumerate(motion.actual_turn()):
                if abs(v) > mx[3 + i]:
                    mx[3 + i] = abs(v)
        self._k += 1
        start, idx = self._start, self.index
        return self.specimen.step(self.dt, [start[j] + pose[i] for j, i in enumerate(idx)],
                                  [velocity[i] for i in idx])
