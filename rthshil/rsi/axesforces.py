"""The interface force on every axis of a multi-axis experiment, from the sensor's six-axis wrench
(pure).

The sensor reads the wrench on the flange in its own axes. :class:`AxesForceChannel` moves it to
the tool frame and removes the change of the tool's weight since the tare as the flange turns
(``[sensor.force.tool]``, :class:`~rthshil.model.toolframe.ToolFrame`; without one the sensor's
axes are the tool's), turns it into the Base's axes by the tool's orientation the robot reports
(RIst A, B, C), and takes each interface axis' component: the force along x, y, z, the moment
about z, y, x for a, b, c (KUKA's order). ``F'_i`` is positive pulling the interface toward the
axis' negative (the one-axis sign: along z the weight it carries), plus ``offsets`` (the sensor
is tared with the specimen hanging at rest: its weight is added back along z).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.toolframe import AXIS_COMPONENT, ToolFrame
from .settings import ForceChannel


@dataclass(frozen=True)
class AxesForceChannel:
    axes: tuple[str, ...]
    offsets: tuple[float, ...]
    channel: ForceChannel = field(default_factory=ForceChannel)  # its sample-age rules and tool

    def __post_init__(self) -> None:
        if len(self.offsets) != len(self.axes):
            raise ValueError("one offset per axis")
        object.__setattr__(self, "_index", [AXIS_COMPONENT[a] for a in self.axes])
        object.__setattr__(self, "_offsets", np.asarray(self.offsets, dtype=float))

    @property
    def tool(self) -> ToolFrame | None:
        return self.channel.tool

    @property
    def stale_after_s(self) -> float:
        return self.channel.stale_after_s

    @property
    def fault_after_s(self) -> float:
        return self.channel.fault_after_s

    @property
    def max_repeats(self) -> int:
        return self.channel.max_repeats

    def force(self, wrench, turn: tuple | None = None) -> np.ndarray:
        """F' per axis (N, N m) of a sensor wrench; ``turn``: the sensor's orientation in the base
        now and at the tare (:class:`~rthshil.rsi.forces.SensorTurn`)."""
        w = np.asarray(wrench, dtype=float)
        tool = self.channel.tool
        if turn is None:
            r_bt = np.eye(3)
        elif tool is not None:
            w = tool.interface_wrench(w, turn[0], turn[1])
            r_bt = turn[0] @ tool.rotation.T  # base <- tool
        else:
            r_bt = turn[0]
        on_flange = np.concatenate([r_bt @ w[:3], r_bt @ w[3:]])
        return -on_flange[self._index] + self._offsets
