"""``[site]`` of a scenario: how ``rthshil site`` maps an OpenSees element onto the robot.

The element's DOFs (its displacement vector ``u``, in the client model's length unit) become the
robot's interface axes by a fixed matrix ``transform`` (axes x DOFs): ``x = T u length_unit_m``
(m, from where the robot stood when the client connected); the measured axis forces ``r`` (N)
go back as ``T^T r / force_unit_n``. The default for a two-node element with one DOF per node is
``[[-1, 1]]`` (the storey drift ``u_j - u_i``), for one DOF ``[[1]]``.

The stiffness answers (``getInitialStiff``/``getTangentStiff``) are ``T^T K T`` with ``K`` the
axis stiffness: ``stiffness_n_per_m`` per axis if given, else identified by a probe when the
client connects (slow mode) or, in the emulated lab, the specimen's own. Damping and mass answers
are ``damping_n_s_per_m``/``mass_kg`` per axis (zero by default: the measured force already holds
the specimen's own).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from ..base.config import ConfigError

AXES = ("z",)  # the interface axes the lab has today: the vertical, as in the paper


def _positive(where: str, v: float) -> None:
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise ConfigError(f"'{where}' must be a positive number, got {v!r}")


@dataclass(frozen=True)
class SlowSettings:
    """``[site.slow]``: each trial displacement is ramped to and held; the force is read settled."""

    max_speed_mm_s: float = 20.0  # the ramp's peak speed
    settle_s: float = 0.04  # at least this long at the target before the position is judged
    average_s: float = 0.02  # the force (and position) is the mean over this window
    tolerance_mm: float = 0.01  # settled: the measured position within this of the target
    settle_timeout_s: float = 1.0  # not settled after this: the command is corrected by the error
    corrections: int = 3  # that many times, then the hold is accepted and counted as unsettled
    same_target_mm: float = 1e-4  # a trial this close to the last one is not imposed again
    probe_mm: float = 0.5  # the stiffness probe's amplitude (when stiffness_n_per_m is not given)
    # a hold (or the probe) waits for fresh force samples: a stale one is never in its mean. No
    # valid force for this long while one is read is a dead sensor (the run faults, the robot held)
    sensor_dead_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("max_speed_mm_s", "settle_s", "average_s", "tolerance_mm", "settle_timeout_s",
                     "same_target_mm", "probe_mm", "sensor_dead_s"):
            _positive(f"site.slow.{name}", getattr(self, name))
        if not (isinstance(self.corrections, int) and 0 <= self.corrections <= 20):
            raise ConfigError(f"'site.slow.corrections' must be 0..20, got {self.corrections!r}")


@dataclass(frozen=True)
class RealtimeSettings:
    """``[site.realtime]``: the client's steps arrive at a fixed rate; the robot moves every cycle."""

    # what makes the robot's motion lead its target: "lead" evaluates the client's own
    # trajectory (its displacement, velocity and acceleration) lead_s ahead; "extrapolation"
    # and "ats" are the project's compensators (rthshil.control.compensators) on the target
    compensator: Literal["none", "lead", "extrapolation", "ats"] = "lead"
    lead_s: float | None = None  # the delay to compensate; unset: the emulated lab's pre-delay
    # the site's clock runs at most this far past the newest target (the motion extrapolated);
    # beyond, it waits for the client (the test slows down there) instead of the robot running
    # ahead of the analysis. Unset: one client step (the client sends its next target after the
    # reply to this one: it needs up to a step to do so); 0: the clock never passes the client
    max_extrapolation_s: float | None = None
    late_after_s: float = 0.0  # a step that arrives later than its instant plus this is late

    def __post_init__(self) -> None:
        if self.lead_s is not None and not (math.isfinite(self.lead_s) and 0.0 <= self.lead_s <= 0.5):
            raise ConfigError(f"'site.realtime.lead_s' must lie in [0, 0.5] s, got {self.lead_s!r}")
        m = self.max_extrapolation_s
        if m is not None and not (math.isfinite(m) and 0.0 <= m <= 0.5):
            raise ConfigError(f"'site.realtime.max_extrapolation_s' must lie in [0, 0.5] s, "
                              f"got {self.max_extrapolation_s!r}")
        if not (math.isfinite(self.late_after_s) and self.late_after_s >= 0):
            raise ConfigError(f"'site.realtime.late_after_s' must be zero or positive, got {self.late_after_s!r}")


@dataclass(frozen=True)
class SiteSettings:
    """``[site]``: the element-to-robot map, units, answers, limits and timeouts."""

    axes: tuple[str, ...] = ("z",)
    dofs: int = 2
    transform: tuple[tuple[float, ...], ...] | None = None  # axes x dofs; unset: see the module
    length_unit_m: float = 1.0
    force_unit_n: float = 1.0
    stiffness_n_per_m: tuple[float, ...] | None = None  # per axis; unset: identified (or the emulated specimen's)
    damping_n_s_per_m: tuple[float, ...] | None = None  # per axis; unset: zero
    mass_kg: tuple[float, ...] | None = None  # per axis; unset: zero
    max_displacement_mm: float = 30.0  # a trial further than this from the start is refused
    settle_s: float = 0.5  # at the start: the robot at rest, its force taken as zero
    silent_after_s: float = 60.0  # no message for this long: the client is lost (the robot held)
    slow: SlowSettings = field(default_factory=SlowSettings)
    realtime: RealtimeSettings = field(default_factory=RealtimeSettings)

    def __post_init__(self) -> None:
        if not self.axes or any(a not in AXES for a in self.axes) or len(set(self.axes)) != len(self.axes):
            raise ConfigError(f"'site.axes' must be distinct axes of {', '.join(AXES)}, got {list(self.axes)!r}")
        if not (isinstance(self.dofs, int) and 1 <= self.dofs <= 64):
            raise ConfigError(f"'site.dofs' must be 1..64, got {self.dofs!r}")
        t = self.matrix
        if len(t) != len(self.axes) or any(len(r) != self.dofs for r in t):
            raise ConfigError(f"'site.transform' must be {len(self.axes)} rows (axes) of {self.dofs} (DOFs)")
        if any(not math.isfinite(v) for r in t for v in r) or any(not any(r) for r in t):
            raise ConfigError("'site.transform': finite values, no axis row of zeros")
        for name in ("length_unit_m", "force_unit_n", "max_displacement_mm", "settle_s", "silent_after_s"):
            _positive(f"site.{name}", getattr(self, name))
        for name in ("stiffness_n_per_m", "damping_n_s_per_m", "mass_kg"):
            v = getattr(self, name)
            if v is None:
                continue
            if len(v) != len(self.axes) or any(not (math.isfinite(x) and x >= 0) for x in v):
                raise ConfigError(f"'site.{name}' must be {len(self.axes)} values (one per axis), zero or "
                                  f"positive, got {list(v)!r}")
            if name == "stiffness_n_per_m" and not all(x > 0 for x in v):
                raise ConfigError(f"'site.stiffness_n_per_m' must be positive, got {list(v)!r}")

    @property
    def matrix(self) -> tuple[tuple[float, ...], ...]:
        """``transform``, or the default for ``dofs`` (one axis: the drift, or the DOF itself)."""
        if self.transform is not None:
            return self.transform
        if self.dofs == 1:
            return ((1.0,),)
        if self.dofs == 2 and len(self.axes) == 1:
            return ((-1.0, 1.0),)
        raise ConfigError(f"'site.transform' must be given for {self.dofs} DOFs on {len(self.axes)} axes")


__all__ = ["AXES", "RealtimeSettings", "SiteSettings", "SlowSettings"]
