"""The command period: the one cycle value of a run, made once and passed down.

The hybrid loop sends one command per *command period*. Against a KR C4 that is the RSI cycle,
4 ms with ``RSI_ON(..., #IPO_FAST)`` or 12 ms with ``#IPO`` (:mod:`rthshil.protocol.cycle`);
in a virtual run the same. Everything that follows from it is read off one
:class:`CommandPeriod`:

* :attr:`~CommandPeriod.steps`: the integrator steps per cycle (4 at 4 ms and 1 ms steps, 12 at
  12 ms): the numerical model keeps robot time, the scenario's ``solver.command_every``;
* :attr:`~CommandPeriod.ipoc_step`: the robot's IPOC advance per datagram (IPOC counts ms);
* :attr:`~CommandPeriod.cycle_s`: the emulator's send period, the server's robot clock, the
  arms' window for estimating reference velocities.

A command line makes it from ``--cycle-ms`` (the only place its unit changes), a cell from its
``[server] cycle_ms``; the server, its tasks and the emulator all get the same object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..base.config import ConfigError

# The paper's: the 4 ms RSI cycle (#IPO_FAST) over 1 ms integrator steps.
DEFAULT_CYCLE_S = 0.004
DEFAULT_DT_S = 0.001


@dataclass(frozen=True)
class CommandPeriod:
    """The command period ``cycle_s`` (s) over integrator steps of ``dt_s`` (s)."""

    cycle_s: float = DEFAULT_CYCLE_S
    dt_s: float = DEFAULT_DT_S

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cycle_s) and self.cycle_s > 0 and math.isfinite(self.dt_s) and self.dt_s > 0):
            raise ConfigError(f"a command period needs a positive cycle and step, got {self.cycle_s!r} s over "
                              f"{self.dt_s!r} s")
        steps = round(self.cycle_s / self.dt_s)
        if steps < 1 or abs(steps * self.dt_s - self.cycle_s) > 1e-9:
            raise ConfigError(f"a command period of {self.cycle_s * 1e3:g} ms is not a whole number of "
                              f"{self.dt_s * 1e3:g} ms integrator steps")

    @classmethod
    def from_ms(cls, cycle_ms: float, dt_s: float = DEFAULT_DT_S) -> "CommandPeriod":
        """The period of ``cycle_ms`` milliseconds (a command line's ``--cycle-ms``)."""
        return cls(cycle_ms * 1e-3, dt_s)

    @property
    def steps(self) -> int:
        """Integrator steps per cycle."""
        return round(self.cycle_s / self.dt_s)

    @property
    def cycle_ms(self) -> float:
        return self.cycle_s * 1e3

    @property
    def ipoc_step(self) -> int:
        """The robot's IPOC advance per datagram (the cycle in whole ms)."""
        step = round(self.cycle_s * 1e3)
        if step < 1 or abs(step - self.cycle_s * 1e3) > 1e-6:
            raise ConfigError(f"an RSI cycle of {self.cycle_s * 1e3:g} ms is not a whole number of milliseconds")
        return step

    def cycles(self, seconds: float) -> int:
        """Whole cycles in ``seconds`` (a settle or a return phase)."""
        return round(seconds / self.cycle_s)


DEFAULT_PERIOD = CommandPeriod()
