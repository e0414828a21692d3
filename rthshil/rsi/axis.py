"""Axis corrections (``AK``): the interface's vertical command as six joint offsets, on the PC.

With an Ethernet config that receives ``AK.A1..A6`` instead of ``RKorr``, the controller moves
the joints it is told. :class:`AxisCorrection` turns the interface's command (a vertical offset
from the start, m) into joint offsets (deg) by the arm model's inverse kinematics
(:class:`~rthshil.transfer.arms.FlangeIK`), started from the robot's own axis angles at RSI_ON
(``ASPos`` of the session's first datagram, else ``AIPos``), so the model's pose need not be
the cell's.
"""

from __future__ import annotations

import math

from ..protocol.codec import RobMessage

ZERO6 = (0.0,) * 6


class AxisCorrection:
    def __init__(self, arm: str):
        self.arm = arm
        self._ik = None
        self.last: tuple[float, ...] = ZERO6

    def start(self, msg: RobMessage) -> str | None:
        """At the first datagram: the IK from the robot's axis angles; a fault text if it sends none."""
        if self._ik is not None:
            return None
        joints = msg.pose("ASPos") or msg.pose("AIPos")
        if joints is None:
            return "axis corrections need the robot's axis angles: add DEF_ASPos to the SEND part"
        from ..transfer.arms import FlangeIK

        self._ik = FlangeIK(self.arm, [math.radians(v) for v in joints])
        return None

    @property
    def started(self) -> bool:
        return self._ik is not None

    def offsets_deg(self, dz_m: float) -> tuple[tuple[float, ...], str | None]:
        """Joint offsets (deg) that move the flange ``dz_m`` vertically; out of reach: the last
        offsets and a fault text (never a wild joint command)."""
        try:
            dq = self._ik.offset(0.0, 0.0, dz_m)  # type: ignore[union-attr]
        except Exception as exc:
            return self.last, f"axis corrections: {exc}"
        self.last = tuple(math.degrees(v) for v in dq)
        return self.last, None
