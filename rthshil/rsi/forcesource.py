"""Force sources: what the ``rths`` task needs of a force/torque sensor, and a registry of vendors.

A :class:`ForceSource` delivers time-stamped wrench samples on the PC's monotonic clock and
answers "the newest valid sample at or before t" without blocking. The server's cell file picks
the implementation by its ``[sensor] vendor`` key, the way python-can picks a bus by its
``interface``: a second sensor vendor is one new module and one :func:`register` call.

Shipped: ``ati-netcanoem``, the ATI Net CAN OEM protocol (also SCHUNK FTM/FTC on CAN), driven by
:class:`ftsensor.FTSensor` on any python-can bus.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence

from ..base.config import ConfigError


class WrenchSample(Protocol):
    t: float  # PC monotonic time (s) the sample belongs to
    wrench: Sequence[float]  # Fx Fy Fz (N), Tx Ty Tz (N m)
    status: int  # the sensor's status word with the sample (0: no error)
    flags: int  # why a sample is invalid (0: valid; timeout, saturated, status error, stuck gauge)


class ForceSource(Protocol):
    def valid_sample_at(self, t: float) -> WrenchSample | None:
        """The newest valid sample at or before ``t`` (monotonic s), or None; never blocks."""
        ...

    @property
    def latest(self) -> WrenchSample | None:
        """The newest sample, valid or not (the monitor shows its status)."""
        ...

    async def start(self) -> Any:
        ...

    async def tare(self, n: int) -> Any:
        ...

    async def stop(self) -> None:
        ...

    def summary(self) -> dict:
        ...


@dataclass(frozen=True)
class SensorSpec:
    """What a factory gets: the bus (INTERFACE:CHANNEL), the device's address and its rate."""

    interface: str
    channel: str
    base_id: int
    rate_hz: float


Factory = Callable[[SensorSpec], ForceSource]


class SensorUnavailable(ConfigError):
    """The sensor's bus or the sensor itself is not there (said in one line, exit code 2)."""
VENDORS: dict[str, Factory] = {}


def register(vendor: str, factory: Factory) -> None:
    if vendor in VENDORS:
        raise ValueError(f"force-sensor vendor '{vendor}' is registered already")
    VENDORS[vendor] = factory


class CanSensor:
    """A CAN sensor driver that owns its python-can bus (shut down on :meth:`stop`)."""

    def __init__(self, spec: SensorSpec, driver_factory: Callable[..., Any]):
        import can

        self.spec = spec
        try:
            self.bus = can.Bus(interface=spec.interface, channel=spec.channel)
        except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
            raise SensorUnavailable(f"no CAN bus {spec.interface}:{spec.channel} ({exc}): check [sensor] "
                                    "interface and channel, or --can") from None
        self.driver = driver_factory(self.bus, spec.base_id, rate_hz=spec.rate_hz)

    def valid_sample_at(self, t: float):
        return self.driver.valid_sample_at(t)

    @property
    def latest(self):
        return self.driver.latest

    async def start(self) -> Any:
        try:
            return await self.driver.start()
        except (TimeoutError, OSError) as exc:
            s = self.spec
            raise SensorUnavailable(f"no force sensor answers at base ID 0x{s.base_id:02X} on {s.interface}:"
                                    f"{s.channel} ({exc or type(exc).__name__}): is it powered and wired? check "
                                    "[sensor] base_id") from None

    async def tare(self, n: int) -> Any:
        try:
            return await self.driver.tare(n)
        except (TimeoutError, OSError) as exc:
            raise SensorUnavailable(f"the force sensor stopped answering during the tare ({exc})") from None

    async def stop(self) -> None:
        try:
            await self.driver.stop()
        finally:
            self.bus.shutdown()

    def summary(self) -> dict:
        return self.driver.summary()


def _ati_netcanoem(spec: SensorSpec) -> ForceSource:
    from ftsensor import FTSensor

    return CanSensor(spec, FTSensor)


register("ati-netcanoem", _ati_netcanoem)


def sensor_status(source: ForceSource) -> dict[str, float]:
    """A force source's numeric counters and its newest sample's status word and flags (what the
    monitor's status shows)."""
    out = {k: v for k, v in source.summary().items() if isinstance(v, (int, float))}
    latest = source.latest
    if latest is not None:
        out["status_word"], out["flags"] = latest.status, latest.flags
    return out


def open_force_source(vendor: str, spec: SensorSpec) -> ForceSource:
    """The force source of ``vendor`` on ``spec``'s bus (not started)."""
    try:
        factory = VENDORS[vendor]
    except KeyError:
        raise ValueError(f"unknown force-sensor vendor '{vendor}' (choose from {', '.join(VENDORS)})") from None
    return factory(spec)
