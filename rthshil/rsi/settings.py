"""The server's configuration for a cell (``rthshil serve --config FILE.toml``).

Every table and key is optional; the defaults are the shipped ones (port 49152 and SENTYPE
``ImFree`` from the shipped Ethernet config, Cartesian ``RKorr`` correction). Paths are relative
to the TOML file's own folder, so a copied folder works where it lands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..base.config import ConfigError, from_mapping, load_toml
from ..model.period import CommandPeriod
from ..model.toolframe import ToolFrame
from ..protocol.cycle import DEFAULT_CYCLE_MS, check_cycle_ms, rsi_period
from .forcesource import VENDORS, SensorSpec

JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")


@dataclass(frozen=True)
class Limits:
    """Bounds on the correction sent (mm, deg), and on what the robot may plausibly report.

    The correction is bounded absolutely (from the RSI_ON pose) and per cycle against the
    correction the robot reports it has applied (``RSol`` minus its value at RSI_ON; the
    server's own last reply where the robot sends no RSol). A reported pose (``RIst``) further
    than ``workspace_mm`` from the RSI_ON pose, or moved faster than ``max_speed_mm_s`` (a KR16
    moves its flange at most about 2 m/s), is rejected and counted, and a trial that had one is
    never learned from. Every value is checked when loaded.
    """

    max_translation_mm: float = 50.0
    max_rotation_deg: float = 5.0
    max_step_mm: float = 0.5  # per cycle: 125 mm/s at 4 ms
    max_step_deg: float = 0.05
    workspace_mm: float = 100.0
    max_speed_mm_s: float = 2000.0
    max_axis_deg: float = 10.0  # axis corrections (AK): absolute, per axis, from the angles at RSI_ON
    max_axis_step_deg: float = 0.1  # per cycle: 25 deg/s at 4 ms
    max_catch_up_cycles: int = 25  # an IPOC gap of more cycles is not integrated through

    def __post_init__(self) -> None:
        for name in ("max_translation_mm", "max_rotation_deg", "max_step_mm", "max_step_deg", "workspace_mm",
                     "max_speed_mm_s", "max_axis_deg", "max_axis_step_deg"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"'limits.{name}' must be a positive number, got {v!r}")
        if self.max_step_mm > self.max_translation_mm:
            raise ConfigError(f"'limits.max_step_mm' ({self.max_step_mm:g}) must not exceed "
                              f"'limits.max_translation_mm' ({self.max_translation_mm:g})")
        if self.max_step_deg > self.max_rotation_deg:
            raise ConfigError(f"'limits.max_step_deg' ({self.max_step_deg:g}) must not exceed "
                              f"'limits.max_rotation_deg' ({self.max_rotation_deg:g})")
        if self.max_axis_step_deg > self.max_axis_deg:
            raise ConfigError(f"'limits.max_axis_step_deg' ({self.max_axis_step_deg:g}) must not exceed "
                              f"'limits.max_axis_deg' ({self.max_axis_deg:g})")
        if self.workspace_mm < self.max_translation_mm:
            raise ConfigError(f"'limits.workspace_mm' ({self.workspace_mm:g}) must be at least "
                              f"'limits.max_translation_mm' ({self.max_translation_mm:g})")
        if not 1 <= self.max_catch_up_cycles <= 1000:
            raise ConfigError(f"'limits.max_catch_up_cycles' must be 1..1000, got {self.max_catch_up_cycles}")


@dataclass(frozen=True)
class ForceChannel:
    """How the sensor's wrench becomes the interface force F' (N, positive pulling down).

    ``F' = sign * wrench[component] + offset_n``. Tare the sensor with the specimen hanging
    free and set ``offset_n`` to its weight (m_exp g), or tare with nothing attached. With a
    ``tool`` the wrench is first moved to the tool frame and the change of the tool's own weight
    since the tare removed, as the flange (its RIst A, B, C) turns.

    Each 1 kHz step takes the newest valid sample at or before its instant. One older than
    ``stale_after_s`` is counted as stale (the last force is held). When the newest valid force
    is older than ``fault_after_s`` the trial is spoiled: it is aborted (never learned from),
    the robot returns to the start and the trial is run again, up to ``max_repeats`` times in a
    campaign (a host that was busy for a moment); one more, and the task faults and the robot is
    stopped (a dead or failing sensor).
    """

    component: int = 2
    sign: float = 1.0
    offset_n: float = 0.0
    stale_after_s: float = 0.0025
    fault_after_s: float = 0.05
    max_repeats: int = 3
    # the sensor-to-tool transform and the tool's weight ([sensor.force.tool]): the wrench is moved
    # to the tool frame and the tool's weight removed as the flange turns before the component is
    # taken (rthshil.model.toolframe); unset: the sensor's own axes, nothing removed
    tool: ToolFrame | None = None

    def force(self, wrench, turn: tuple | None = None) -> float:
        """F' (N) of a sensor wrench. ``turn``: (the sensor's orientation in the base now, at the
        tare[, the tool's affine map there]), needed with a ``tool``; the map
        (:meth:`ToolFrame.affine`, as :class:`~rthshil.rsi.forces.SensorTurn` gives it once per
        orientation) saves working it out per sample."""
        if self.tool is None or turn is None:
            return self.sign * wrench[self.component] + self.offset_n
        a, c = turn[2:4] if len(turn) > 2 else self.tool.affine(turn[0], turn[1])
        return self.sign * (float(np.dot(a[self.component], wrench)) + float(c[self.component])) + self.offset_n

    def forces(self, wrenches: list, turn: tuple | None = None) -> list[float]:
        """:meth:`force` of each wrench (the samples of one datagram, at one orientation)."""
        return [self.force(w, turn) for w in wrenches]

    def __post_init__(self) -> None:
        if self.component not in range(6):
            raise ConfigError(f"force.component must be 0..5 (Fx Fy Fz Tx Ty Tz), got {self.component}")
        if not 0 < self.stale_after_s <= self.fault_after_s:
            raise ConfigError("force.stale_after_s must be positive and at most force.fault_after_s")
        if self.max_repeats < 0:
            raise ConfigError(f"force.max_repeats must be zero or more, got {self.max_repeats}")


@dataclass(frozen=True)
class SineSettings:
    """Amplitude (mm) and frequency (Hz) per axis X, Y, Z; faded in and out over ``ramp_s``.

    With ``axes`` (``["A1"]``, ...) the sine runs in joint space instead, through axis
    corrections (``AK``): ``amplitude_deg`` at ``axis_frequency_hz`` on each axis named.
    """

    amplitude_mm: tuple[float, float, float] = (5.0, 5.0, 5.0)
    frequency_hz: tuple[float, float, float] = (0.5, 0.7, 1.0)
    duration_s: float = 90.0
    ramp_s: float = 1.0
    axes: tuple[str, ...] = ()
    amplitude_deg: float = 1.0
    axis_frequency_hz: float = 0.5

    def __post_init__(self) -> None:
        bad = [a for a in self.axes if a not in JOINTS]
        if bad:
            raise ConfigError(f"sine.axes: {', '.join(bad)} (axes are {', '.join(JOINTS)})")
        if not self.duration_s > 0 or self.ramp_s < 0:
            raise ConfigError("sine.duration_s must be positive and sine.ramp_s zero or more")


@dataclass(frozen=True)
class ServerSection:
    listen: str = "0.0.0.0"  # address to bind; the port comes from the Ethernet config
    interface: str = ""  # bind to this network card only (SO_BINDTODEVICE, needs CAP_NET_RAW), e.g. "eth1"
    port: int = 0  # the port the controller is set up for (0: take the Ethernet config's)
    sentype: str = ""  # the SENTYPE the controller is set up for ("": take the config's)
    robot: str = "127.0.0.1"  # the KR C4's RSI address: replies go to it only
    ethernet_config: str = ""  # empty: the shipped RTHS_RSI_ETHERNET.xml
    signal_flow: str = ""  # the .rsix (RSI 4+) or .rsi.xml (RSI 3), for rthshil doctor
    krl_program: str = ""  # the KRL .src, for rthshil doctor
    correction: str = "absolute"  # the RSI_ON mode the tasks are written for
    cycle_ms: float = DEFAULT_CYCLE_MS  # 4 for #IPO_FAST, 12 for #IPO: the command period of every task
    watchdog_ms: float = 100.0
    record_dir: str = "records"
    message: str = "rthshil"

    def __post_init__(self) -> None:
        check_cycle_ms(self.cycle_ms, "server.cycle_ms")
        if not self.watchdog_ms > 0:
            raise ConfigError(f"'server.watchdog_ms' must be positive, got {self.watchdog_ms}")

    @property
    def period(self) -> CommandPeriod:
        """The command period of every task of this cell: the RSI cycle."""
        return rsi_period(self.cycle_ms, "server.cycle_ms")


@dataclass(frozen=True)
class SensorSection:
    vendor: str = "ati-netcanoem"  # the force source (rthshil.forcesource.VENDORS)
    interface: str = "socketcan"
    channel: str = "can0"
    base_id: int = 0x20
    rate_hz: float = 1000.0
    tare_samples: int = 100
    force: ForceChannel = field(default_factory=ForceChannel)

    def __post_init__(self) -> None:
        if self.vendor not in VENDORS:
            raise ConfigError(f"'sensor.vendor' must be one of {', '.join(VENDORS)}, got {self.vendor!r}")
        if not self.rate_hz > 0:
            raise ConfigError(f"'sensor.rate_hz' must be positive, got {self.rate_hz}")

    def spec(self, bus: str | None = None) -> SensorSpec:
        """The bus to open: ``bus`` (INTERFACE:CHANNEL, e.g. from ``--can``) or the section's."""
        iface, _, channel = (bus or f"{self.interface}:{self.channel}").partition(":")
        return SensorSpec(iface, channel, self.base_id, self.rate_hz)


@dataclass(frozen=True)
class TrialHealth:
    """When a trial was spoiled by the host, not by the experiment: it is not learned from and is
    run again, like a trial with a stale sensor (counted against ``[sensor.force] max_repeats``).

    ``max_late_share``: the share of the trial's command cycles that were late, the robot holding
    its last correction (its ``Delay`` count) or the PC missing the robot's datagram (an IPOC
    gap). ``max_stale_force_share``: the share of the trial's 1 ms steps whose force sample was
    older than ``[sensor.force] stale_after_s``. The defaults come from loopbacks on the 2-core
    machine: idle, and beside a process that keeps one core busy, no trial passed 4 % late or 3 %
    stale; beside the full test suite the trials that spoiled the next ones' learning had 2.6-10 %
    late or 12-16 % stale, the ones that did not at most 2 % and 6 % (docs/loopback.md).
    """

    max_late_share: float = 0.03
    max_stale_force_share: float = 0.10
    # and the longest run of late or missed cycles in a row (s): a stall the share does not see
    # (25 cycles in a row, 100 ms of a held correction, made a 1.4 mm error in a loopback on an
    # otherwise idle machine, and learning carried it into the next trials); whole-machine
    # pauses of up to 38 ms were measured without harm
    max_late_run_s: float = 0.06

    def __post_init__(self) -> None:
        for name in ("max_late_share", "max_stale_force_share"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v <= 1.0):
                raise ConfigError(f"'experiment.health.{name}' must be a share in (0, 1], got {v!r}")
        v = self.max_late_run_s
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
            raise ConfigError(f"'experiment.health.max_late_run_s' must be a positive number of seconds, got {v!r}")


@dataclass(frozen=True)
class ExperimentSection:
    scenario: str = "kist-table2"
    arm: str = "kr16"  # the robot model whose inverse kinematics turn Z into axis corrections (AK configs)
    trials: int = 20
    settle_s: float = 1.0
    return_s: float = 2.0
    health: TrialHealth = field(default_factory=TrialHealth)
    # probe for the specimen before the first trial and correct the interface's zero
    # (rthshil.control.touchoff; its limits are the scenario's [touch_off])
    touch_off: bool = False


@dataclass(frozen=True)
class RealtimeSection:
    priority: int | None = None  # SCHED_FIFO priority, e.g. 80
    cpus: list[int] | None = None
    lock_memory: bool = False

    def __post_init__(self) -> None:
        p = self.priority
        if p is not None and not 1 <= p <= 99:
            raise ConfigError(f"'realtime.priority' must be a whole number from 1 to 99 (SCHED_FIFO's), got {p!r}")
        if self.cpus is not None and not (self.cpus and all(c >= 0 for c in self.cpus)):
            raise ConfigError(f"'realtime.cpus' must be a list of CPU numbers (0 or more), got {self.cpus!r}")


@dataclass(frozen=True)
class ServeConfig:
    server: ServerSection = field(default_factory=ServerSection)
    limits: Limits = field(default_factory=Limits)
    sensor: SensorSection = field(default_factory=SensorSection)
    experiment: ExperimentSection = field(default_factory=ExperimentSection)
    sine: SineSettings = field(default_factory=SineSettings)
    realtime: RealtimeSection = field(default_factory=RealtimeSection)
    base_dir: str = "."

    def path(self, relative: str) -> Path:
        p = Path(relative)
        return p if p.is_absolute() else Path(self.base_dir) / p


def load_serve_config(path: str | Path | None) -> ServeConfig:
    if path is None:
        return ServeConfig()
    data = load_toml(path)
    cfg = from_mapping(ServeConfig, data)
    return replace(cfg, base_dir=str(Path(path).resolve().parent))
