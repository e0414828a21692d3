"""The simulated transfer system of a multi-axis run: one delayed 1-D actuator per axis and the
multi-axis specimen under the interface (pure, 1 ms per :meth:`MultiAxisPlant.step`).

Each axis is the one-axis :class:`~rthshil.transfer.plant.Plant` (its pre-delay, actuator and
post-delay, the same objects), with no specimen of its own: the specimen
(:mod:`rthshil.model.specimen3d`) is driven by every axis' position and velocity together.
"""

from __future__ import annotations

import numpy as np

from ..model.specimen3d import MultiAxisSpecimen
from .plant import Plant, VerticalMotion
from .settings import TransferSettings


class MultiAxisPlant:
    def __init__(self, transfer: TransferSettings, dt: float, start: np.ndarray, specimen: MultiAxisSpecimen,
                 command_steps: int | None = None):
        self.dt = dt
        self.start = np.asarray(start, dtype=float)
        self.specimen = specimen
        motions = [VerticalMotion(transfer.actuator, dt, float(x), transfer.actuator_options, command_steps)
                   for x in self.start]
        self.axes = [Plant(m, transfer.pre_delay_s, transfer.post_delay_s, dt, None, controller=transfer.controller)
                     for m in motions]
        self._act = [m.actuator for m in motions]
        self.reset()

    @property
    def limit_violations(self) -> int:
        return sum(a.limit_violations for a in self._act)

    def reset(self) -> None:
        for p in self.axes:
            p.reset()
        self.specimen.reset(self.start)
        self.t = 0.0
        self.k = 0

    @property
    def force(self) -> np.ndarray:
        return self.specimen.force

    def command(self, t: float, reference: np.ndarray) -> None:
        for p, x in zip(self.axes, reference):
            p.command(t, (float(x),))

    def step(self) -> np.ndarray:
        """Advance 1 ms; the specimen's force per axis at the new time."""
        for p in self.axes:
            p.step()
        self.k += 1
        self.t = self.k * self.dt
        pos = np.array([a.position for a in self._act])
        vel = np.array([a.velocity for a in self._act])
        return self.specimen.step(self.dt, pos, vel)

    def positions(self) -> np.ndarray:
        """Where the actuators are now (before the post-delay)."""
        return np.array([a.position for a in self._act])

    def measured(self, t: float) -> np.ndarray:
        return np.array([p.measured(t)[0] for p in self.axes])
