"""The server's configuration for a cell (``rthshil serve --config FILE.toml``).

Every table and key is optional; the defaults are the shipped ones (port 49152 and SENTYPE
``ImFree`` from the shipped Ethernet config, Cartesian ``RKorr`` correction). Paths are relative
to the TOML file's own folder, so a copied folder works where it lands.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from ..config import ConfigError, from_mapping, load_toml
from ..forcesource import VENDORS, SensorSpec
from .cycle import DEFAULT_CYCLE_MS, check_cycle_ms
from .server import Limits
from .tasks import ForceChannel, SineSettings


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
class ExperimentSection:
    scenario: str = "kist-table2"
    arm: str = "kr16"  # the robot model whose inverse kinematics turn Z into axis corrections (AK configs)
    trials: int = 20
    settle_s: float = 1.0
    return_s: float = 2.0


@dataclass(frozen=True)
class RealtimeSection:
    priority: int | None = None  # SCHED_FIFO priority, e.g. 80
    cpus: list[int] | None = None
    lock_memory: bool = False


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
