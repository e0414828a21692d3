"""The KR C4's RSI behaviour (pure): corrections, limits, monitor, HOLDON, Stop, timeouts.

Once per cycle :meth:`RsiController.end_cycle` is told the reply that arrived for the
datagram just sent (or that none did). It then

* counts a missing or mismatched reply as late (``Delay``); at ``Timeout`` late cycles
  (consecutive or cumulative, a setting) RSI stops with ``KSS29002 ETHERNET1 return error
  RSITimeout``;
* applies HOLDON: a RECEIVE element missing from a reply keeps its last value if its
  ``HOLDON="1"``, else falls to 0;
* obeys ``Stop``;
* turns the ``RKorr`` values into the correction in force: ``absolute`` (from the RSI_ON pose)
  or ``relative`` (added up cycle by cycle), in the Base frame;
* checks POSCORRMON (``MaxTrans`` on the translation's length, ``MaxRotAngle``): a violation
  stops RSI with ``KSS26xxx POSCORRMON ...``; then clamps to the POSCORR limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rthshil.protocol.ethernet import EthernetConfig


@dataclass(frozen=True)
class PosCorr:
    lower_mm: tuple[float, float, float] = (-50.0, -50.0, -50.0)
    upper_mm: tuple[float, float, float] = (50.0, 50.0, 50.0)
    max_rot_deg: float = 5.0


@dataclass(frozen=True)
class PosCorrMon:
    max_trans_mm: float = 60.0
    max_rot_deg: float = 6.0


@dataclass(frozen=True)
class AxisCorr:
    """The AXISCORR object's limits on the axis correction (deg, per axis A1..A6)."""

    lower_deg: tuple[float, ...] = (-10.0,) * 6
    upper_deg: tuple[float, ...] = (10.0,) * 6


@dataclass(frozen=True)
class AxisCorrMon:
    """AXISCORRMON: a wanted axis correction beyond this (deg, per axis) stops RSI."""

    max_deg: tuple[float, ...] = (12.0,) * 6


class RsiStopped(Exception):
    """RSI has stopped; ``message`` is what the pendant would show, ``error`` if it is a fault."""

    def __init__(self, message: str, error: bool):
        super().__init__(message)
        self.message = message
        self.error = error


AXES = ("X", "Y", "Z", "A", "B", "C")
JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")



class RsiController:
    def __init__(self, config: EthernetConfig, mode: str = "absolute", timeout: int = 100,
                 timeout_mode: str = "consecutive", poscorr: PosCorr = PosCorr(),
                 monitor: PosCorrMon = PosCorrMon(), axiscorr: AxisCorr = AxisCorr(),
                 axismon: AxisCorrMon = AxisCorrMon()):
        if mode not in ("absolute", "relative"):
            raise ValueError("correction mode must be absolute or relative")
        if timeout_mode not in ("consecutive", "cumulative"):
            raise ValueError("timeout mode must be consecutive or cumulative")
        self.mode = mode
        self.timeout = timeout
        self.timeout_mode = timeout_mode
        self.poscorr = poscorr
        self.monitor = monitor
        self.holdon = {c.tag: c.holdon for c in config.receive}
        self.held: dict[str, float | str] = {c.tag: 0.0 for c in config.receive}
        self.space = config.correction_space()
        self.axiscorr, self.axismon = axiscorr, axismon
        self.corr_tags = [f"AK.{a}" for a in JOINTS] if self.space == "axis" else [f"RKorr.{a}" for a in AXES]
        self.late_total = 0  # the Delay the controller reports
        self.late_run = 0
        self.good = 0
        self.total = [0.0] * 6  # the correction in force (mm, deg)
        self.stopped: RsiStopped | None = None
        self.message = ""

    def end_cycle(self, reply: dict[str, float | str] | None) -> tuple[float, ...]:
        """Account the cycle's reply (None: late or missing); returns the correction in force."""
        if self.stopped:
            raise self.stopped
        if reply is None:
            self.late_total += 1
            self.late_run += 1
            count = self.late_run if self.timeout_mode == "consecutive" else self.late_total
            if count >= self.timeout:
                self._stop(f"KSS29002 ETHERNET1 return error RSITimeout ({count} late packets"
                           f"{' in a row' if self.timeout_mode == 'consecutive' else ''}); "
                           "Stop by $CORRECTION function", error=True)
            return tuple(self.total)  # no new correction: the last one stays in force
        self.late_run = 0
        self.good += 1
        for tag, keep in self.holdon.items():
            if tag in reply:
                self.held[tag] = reply[tag]
            elif not keep:
                self.held[tag] = "" if isinstance(self.held[tag], str) else 0.0
        if isinstance(self.held.get("DEF_EStr"), str):
            self.message = self.held["DEF_EStr"]  # type: ignore[assignment]
        if self.held.get("Stop"):
            self._stop("RSI stopped by the sensor's Stop signal", error=False)
        step = [float(self.held.get(t, 0.0)) for t in self.corr_tags]
        wanted = step if self.mode == "absolute" else [a + b for a, b in zip(self.total, step)]
        if self.space == "axis":
            return self._axes(wanted)
        mon = self.monitor
        trans = math.sqrt(wanted[0] ** 2 + wanted[1] ** 2 + wanted[2] ** 2)
        if trans > mon.max_trans_mm:
            self._stop(f"KSS26xxx POSCORRMON: maximum translation exceeded ({trans:.2f} mm > "
                       f"{mon.max_trans_mm:g} mm)", error=True)
        rot = max(abs(v) for v in wanted[3:])
        if rot > mon.max_rot_deg:
            self._stop(f"KSS26xxx POSCORRMON: maximum rotation exceeded ({rot:.3f} deg > "
                       f"{mon.max_rot_deg:g} deg)", error=True)
        pc = self.poscorr
        for i in range(3):
            wanted[i] = min(pc.upper_mm[i], max(pc.lower_mm[i], wanted[i]))
        for i in range(3, 6):
            wanted[i] = min(pc.max_rot_deg, max(-pc.max_rot_deg, wanted[i]))
        self.total = wanted
        return tuple(wanted)

    def _axes(self, wanted: list[float]) -> tuple[float, ...]:
        """AXISCORRMON, then the AXISCORR limits, on the axis correction (deg)."""
        for i, v in enumerate(wanted):
            if abs(v) > self.axismon.max_deg[i]:
                self._stop(f"KSS26xxx AXISCORRMON: axis {JOINTS[i]} correction exceeded ({v:.3f} deg, "
                           f"max {self.axismon.max_deg[i]:g} deg)", error=True)
        lim = self.axiscorr
        wanted = [min(lim.upper_deg[i], max(lim.lower_deg[i], v)) for i, v in enumerate(wanted)]
        self.total = wanted
        return tuple(wanted)

    def _stop(self, message: str, error: bool) -> None:
        self.stopped = RsiStopped(message, error)
        raise self.stopped
