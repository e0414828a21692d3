"""The RSI cycles: the command periods a KR C4 runs RSI at.

The KR C4 exchanges one datagram per interpolation cycle, 4 ms with ``RSI_ON(#..., #IPO_FAST)``
or 12 ms with ``#IPO``. Its IPOC time stamp counts milliseconds, so it advances by the cycle in
ms per datagram. A run's :class:`~rthshil.model.period.CommandPeriod` is made once from the
cycle (the cell's ``[server] cycle_ms``, or ``--cycle-ms``) by :func:`rsi_period`;
``rthshil doctor`` checks it against the KRL.
"""

from __future__ import annotations

from ..base.config import ConfigError
from ..model.period import DEFAULT_DT_S, CommandPeriod

CYCLES_MS: dict[str, float] = {"IPO_FAST": 4.0, "IPO": 12.0}  # RSI_ON's cycle argument -> ms
DEFAULT_CYCLE_MS = CYCLES_MS["IPO_FAST"]


def check_cycle_ms(cycle_ms: float, what: str = "cycle_ms") -> float:
    """``cycle_ms`` if it is an RSI cycle, else a :class:`ConfigError` naming the setting."""
    if cycle_ms not in CYCLES_MS.values():
        raise ConfigError(f"'{what}' must be 4 (#IPO_FAST) or 12 (#IPO), got {cycle_ms!r}")
    return float(cycle_ms)


def rsi_period(cycle_ms: float, what: str = "cycle_ms", dt_s: float = DEFAULT_DT_S) -> CommandPeriod:
    """The command period of an RSI cycle of ``cycle_ms`` (checked: 4 or 12)."""
    return CommandPeriod.from_ms(check_cycle_ms(cycle_ms, what), dt_s)
