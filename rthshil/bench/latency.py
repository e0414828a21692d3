"""``rthshil bench latency``: the paper's 32 ms check of the link, as a benchmark's report.

The measurement is :mod:`rthshil.lab.latency` (a sine over RSI, against a real KR C4 or the
emulator); this adds the verdict against the expected delay and the figure.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from ..lab.latency import report, run_latency
from ..model.period import CommandPeriod
from ..transfer.settings import TransferSettings


def run(duration_s: float, robot: str, port: int, emulated: TransferSettings | None, period: CommandPeriod,
        expect_ms: float, tolerance_ms: float, plots: str | None = None) -> dict:
    measured = asyncio.run(run_latency(duration_s, robot, port, emulated, period=period))
    out = report(measured, expect_ms, tolerance_ms)
    out["actuator"] = emulated.actuator if emulated is not None else "real robot"
    if plots:
        from ..studies.plots import latency_trace

        out["plots"] = [str(latency_trace(measured["result"], Path(plots) / "latency_command_vs_measured.png"))]
    return out
