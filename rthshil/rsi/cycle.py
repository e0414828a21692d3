"""The RSI cycle: the one command period every part of a run follows.

The KR C4 exchanges one datagram per interpolation cycle, 4 ms with ``RSI_ON(#..., #IPO_FAST)``
or 12 ms with ``#IPO``. Its IPOC time stamp counts milliseconds, so it advances by the cycle in
ms per datagram. The command period of the hybrid loop, the steps it integrates per datagram,
the emulator's send period and the server's robot clock all derive from this one number (the
cell's ``[server] cycle_ms``, or ``--cycle-ms``); ``rthshil doctor`` checks it against the KRL.
"""

from __future__ import annotations

from ..config import ConfigError
from ..scenario import DEFAULT_COMMAND_PERIOD_S

CYCLES_MS: dict[str, float] = {"IPO_FAST": 4.0, "IPO": 12.0}  # RSI_ON's cycle argument -> ms
DEFAULT_CYCLE_MS = CYCLES_MS["IPO_FAST"]
DEFAULT_CYCLE_S = DEFAULT_CYCLE_MS * 1e-3
assert DEFAULT_CYCLE_S == DEFAULT_COMMAND_PERIOD_S  # the scenarios' default period is the default cycle


def check_cycle_ms(cycle_ms: float, what: str = "cycle_ms") -> float:
    """``cycle_ms`` if it is an RSI cycle, else a :class:`ConfigError` naming the setting."""
    if cycle_ms not in CYCLES_MS.values():
        raise ConfigError(f"'{what}' must be 4 (#IPO_FAST) or 12 (#IPO), got {cycle_ms!r}")
    return float(cycle_ms)


def ipoc_step_of(cycle_s: float) -> int:
    """IPOC advance per datagram (the cycle in ms)."""
    step = round(cycle_s * 1e3)
    if step < 1 or abs(step - cycle_s * 1e3) > 1e-6:
        raise ConfigError(f"an RSI cycle of {cycle_s * 1e3:g} ms is not a whole number of milliseconds")
    return step
