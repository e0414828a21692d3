"""What the robot reports is plausible, and what is sent to it is bounded (pure).

:class:`LimitGuard` holds a session's reference poses and applies :class:`~rthshil.rsi.settings.Limits`:

* :meth:`~LimitGuard.plausible`: a reported pose (``RIst``) further than ``workspace_mm`` from
  the RSI_ON pose, or moved faster than ``max_speed_mm_s``, or a reported applied correction
  (``RSol``, or ``ASPos`` for axis corrections, minus its value at RSI_ON) beyond the correction's
  reach, is implausible: the datagram is rejected (counted by the server, and a trial that had
  one is never learned from);
* :meth:`~LimitGuard.bound`: the correction is bounded absolutely (from the RSI_ON pose, per
  axis) and per cycle against the correction the robot reports it has applied (the server's own
  last reply where the robot sends no RSol), the rotations A, B, C as the translations (their
  differences taken across KUKA's +-180 deg wrap). A non-finite value keeps the last one and is a fault.
"""

from __future__ import annotations

import math
from typing import Sequence

from ..model.period import CommandPeriod
from ..protocol.codec import RobMessage
from .settings import Limits


def _turn(deg: float) -> float:
    """An angle difference (deg) in [-180, 180): KUKA's A, B, C wrap at +-180 (a flange pointing
    down has C near 180, and a small turn past it reads near -180)."""
    return (deg + 180.0) % 360.0 - 180.0


class LimitGuard:
    def __init__(self, limits: Limits, space: str, period: CommandPeriod):
        self.limits = limits
        self.axis_space = space == "axis"
        self.max_step_mm_per_cycle = limits.max_speed_mm_s * period.cycle_s
        self.reset_session()

    def reset_session(self) -> None:
        self._pose0: tuple[float, ...] | None = None  # RIst at RSI_ON (the session's first datagram)
        self._last_pose: tuple[float, ...] | None = None
        self._sol0: tuple[float, ...] | None = None  # RSol (ASPos) at RSI_ON: the applied correction is RSol - this
        self.applied: tuple[float, ...] | None = None

    def start(self, msg: RobMessage) -> None:
        """RSI_ON: the session's reference poses."""
        pose = msg.pose("RIst")
        self._pose0 = pose
        self._last_pose = pose
        sol = msg.pose("ASPos" if self.axis_space else "RSol")
        self._sol0 = sol
        self.applied = (0.0,) * 6 if sol is not None else None

    def plausible(self, msg: RobMessage, cycles: int) -> str | None:
        """None, or why the datagram's pose or reported correction is implausible."""
        pose = msg.pose("RIst")
        lim = self.limits
        if pose is not None:
            ref = self._pose0
            if ref is not None:
                if max(abs(pose[0] - ref[0]), abs(pose[1] - ref[1]), abs(pose[2] - ref[2])) > lim.workspace_mm:
                    return "implausible_pose"
                last = self._last_pose
                reach = self.max_step_mm_per_cycle * cycles
                if max(abs(pose[0] - last[0]), abs(pose[1] - last[1]), abs(pose[2] - last[2])) > reach:  # type: ignore[index]
                    return "implausible_speed"
            elif max(abs(pose[0]), abs(pose[1]), abs(pose[2])) > 1e5:  # beyond any robot's reach, in mm
                return "implausible_pose"
        if self.axis_space:
            sol = msg.pose("ASPos")
            if sol is not None and self._sol0 is not None:
                applied = tuple(a - b for a, b in zip(sol, self._sol0))
                if max(map(abs, applied)) > lim.max_axis_deg + lim.max_axis_step_deg:
                    return "implausible_correction"
                self.applied = applied
        else:
            sol = msg.pose("RSol")
            if sol is not None and self._sol0 is not None:
                s0 = self._sol0
                applied = (sol[0] - s0[0], sol[1] - s0[1], sol[2] - s0[2],
                           _turn(sol[3] - s0[3]), _turn(sol[4] - s0[4]), _turn(sol[5] - s0[5]))
                if max(abs(applied[0]), abs(applied[1]), abs(applied[2])) > lim.max_translation_mm + lim.max_step_mm:
                    return "implausible_correction"
                if max(abs(applied[3]), abs(applied[4]), abs(applied[5])) > lim.max_rotation_deg + lim.max_step_deg:
                    return "implausible_correction"
                self.applied = applied
        if pose is not None:
            self._last_pose = pose
        return None

    def bound(self, corr: Sequence[float], last: Sequence[float]) -> tuple[list[float], bool, bool]:
        """``corr`` bounded absolutely and per cycle from ``last`` (the last correction sent) or
        the applied one; returns (bounded, clipped, non_finite)."""
        lim = self.limits
        out = list(last)
        applied = self.applied
        clipped = nonfinite = False
        for axis in range(6):
            v = corr[axis]
            if self.axis_space:
                cap, step = lim.max_axis_deg, lim.max_axis_step_deg
                prev = applied[axis] if applied is not None else last[axis]
            elif axis < 3:
                cap, step = lim.max_translation_mm, lim.max_step_mm
                prev = applied[axis] if applied is not None else last[axis]
            else:
                cap, step = lim.max_rotation_deg, lim.max_step_deg
                prev = applied[axis] if applied is not None else last[axis]
            if not math.isfinite(v):  # NaN or inf: keep the last value (the server stops)
                nonfinite = clipped = True
                continue
            target = min(cap, max(-cap, v))
            target = min(prev + step, max(prev - step, target))
            target = min(cap, max(-cap, target))
            if target != v:
                clipped = True
            out[axis] = target
        return out, clipped, nonfinite
