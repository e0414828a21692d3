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
        object.__setattr__(self, "_cache", [object(), None, None, None])  # the last turn (none yet), its M, k, rows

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
        m, c = self._at(turn)
        return m @ np.asarray(wrench, dtype=float) + c

    def forces(self, wrenches: list, turn: tuple | None = None) -> list[list[float]]:
        """:meth:`force` of each wrench (the samples of one datagram, at one orientation), as
        lists of floats: the hot path's, the map's rows as floats (a few products of six terms
        cost less than numpy's call overhead)."""
        rows = self._rows(turn)
        out = []
        for w in wrenches:
            w0, w1, w2, w3, w4, w5 = w
            out.append([m0 * w0 + m1 * w1 + m2 * w2 + m3 * w3 + m4 * w4 + m5 * w5 + k
                        for m0, m1, m2, m3, m4, m5, k in rows])
        return out

    def _at(self, turn: tuple | None) -> tuple[np.ndarray, np.ndarray]:
        """``M``, ``k`` at this orientation: worked out once per new one."""
        cache = self._cache
        if turn is not cache[0]:
            cache[0] = turn
            m, k = cache[1], cache[2] = self._affine(turn)
            cache[3] = [(*r, c) for r, c in zip(m.tolist(), k.tolist())]
        return cache[1], cache[2]

    def _rows(self, turn: tuple | None) -> list[tuple[float, ...]]:
        """The map's rows ``(M_i0 .. M_i5, k_i)`` as floats, at this orientation."""
        self._at(turn)
        return self._cache[3]

    def _affine(self, turn: tuple | None) -> tuple[np.ndarray, np.ndarray]:
        """``M``, ``k`` with ``F' = M w + k`` at this orientation (the steps of :meth:`force`'s
        docstring, linear in the wrench: the tool's weight change is in the constant)."""
        tool = self.channel.tool
        to_tool, c = np.eye(6), np.zeros(6)  # the sensor's axes are the tool's
        if turn is None:
            r_bt = np.eye(3)
        elif tool is not None:  # tool.interface_wrench(w) = A w + c at this orientation
            to_tool, c = turn[2:4] if len(turn) > 2 else tool.affine(turn[0], turn[1])
            r_bt = turn[0] @ tool.rotation.T  # base <- tool
        else:
            r_bt = turn[0]
        to_base = np.zeros((6, 6))
        to_base[:3, :3] = to_base[3:, 3:] = r_bt
        idx = self._index
        return -(to_base @ to_tool)[idx], self._offsets - (to_base @ c)[idx]
