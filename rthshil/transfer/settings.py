"""The transfer system a run uses: delays each side, the actuator and its options, the KR C4's
imperfections (SI units).

:class:`TransferSettings` is resolved once, from a scenario's ``[transfer]`` table
(:class:`~rthshil.model.settings.TransferDefaults`) and what a command line gives instead; the
virtual experiment, the loopback, sweeps and studies all take it as it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TypeVar

from ..base.config import ConfigError
from ..model.multiscenario import MultiAxisScenario
from ..model.scenario import Scenario
from ..model.settings import ControllerImperfections, TransferDefaults
from .registry import ACTUATORS, actuator_kind

S = TypeVar("S", Scenario, MultiAxisScenario)


def _is_arm(name: str) -> bool:
    return actuator_kind(name).arm


def arm_options(spec: TransferDefaults) -> dict:
    """The options a scenario's ``[transfer]`` gives its arm (none for the 1-D actuators)."""
    if spec.actuator is None or not _is_arm(spec.actuator):
        return {}
    out: dict = {"motion_model": spec.motion_model or "independent"}
    if spec.joint_bandwidth_hz > 0.0:
        out["joint_bandwidth_hz"] = spec.joint_bandwidth_hz
    if spec.controller.gravity_compensation != 1.0:
        out["gravity_compensation"] = spec.controller.gravity_compensation
    return out


@dataclass(frozen=True)
class TransferSettings:
    """The simulated transfer system: delays on each side and the actuator."""

    pre_delay_s: float = 0.010
    post_delay_s: float = 0.010
    actuator: str = "second-order"
    actuator_options: dict = field(default_factory=dict)
    controller: ControllerImperfections = field(default_factory=ControllerImperfections)

    @classmethod
    def of(cls, scenario: Scenario, actuator: str | None = None, delay_s: float | None = None,
           motion_model: str | None = None, options: dict | None = None,
           default_actuator: str = "second-order") -> "TransferSettings":
        """The transfer system of the scenario's ``[transfer]``, with what a command line gives
        instead (``delay_s``: both sides; ``options``: a 1-D actuator's) and its defaults."""
        return cls.of_defaults(scenario.transfer, actuator, delay_s, motion_model, options, default_actuator)

    @classmethod
    def of_defaults(cls, spec: TransferDefaults, actuator: str | None = None, delay_s: float | None = None,
                    motion_model: str | None = None, options: dict | None = None,
                    default_actuator: str = "second-order") -> "TransferSettings":
        """:meth:`of` from a ``[transfer]`` table itself (a multi-axis scenario's)."""
        name = actuator or spec.actuator or default_actuator
        if name not in ACTUATORS:
            raise ConfigError(f"transfer.actuator '{name}': not one of {', '.join(ACTUATORS)}")
        pre = delay_s if delay_s is not None else (spec.pre_delay_s if spec.pre_delay_s is not None else 0.010)
        post = delay_s if delay_s is not None else (spec.post_delay_s if spec.post_delay_s is not None else pre)
        mm = motion_model or spec.motion_model
        opts = arm_options(replace(spec, actuator=name, motion_model=mm)) if _is_arm(name) else dict(options or {})
        return cls(pre, post, name, opts, spec.controller)

    @property
    def round_trip_s(self) -> float:
        """The delays on both sides together (s): what a compensator must make up for."""
        return self.pre_delay_s + self.post_delay_s

    def applied_to(self, scenario: S) -> S:
        """The scenario with what follows from this transfer system: a compensator whose delay the
        scenario leaves unset compensates this system's round trip."""
        comp = scenario.compensator
        if comp.kind != "none" and comp.delay_s is None:
            delay = self.round_trip_s if comp.kind != "ats" else min(self.round_trip_s, comp.a1_max_s)
            return replace(scenario, compensator=replace(comp, delay_s=delay))
        return scenario
