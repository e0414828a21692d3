"""``rthshil bench soak``: the fully emulated experiment for minutes on end, watched per minute.

A :class:`SoakMonitor` listener (the runner's housekeeping side, never the hot path) samples the
process's resident memory every second and, every minute, the late packets (the robot's count)
and the reply latency's p99 of that minute. After a warm-up the memory must stay flat: the
slope of a least-squares line through the per-second samples is reported in kB/s.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from ..model.period import CommandPeriod
from ..model.scenario import Scenario
from ..rsi.listener import Listener
from ..transfer.settings import TransferSettings


def rss_bytes() -> int:
    """Resident set size of this process (Linux /proc; 0 where unavailable)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


class SoakMonitor(Listener):
    def __init__(self, server, emulator, minute_s: float = 60.0):
        self.server, self.emulator = server, emulator
        self.minute_s = minute_s
        self.t0 = time.monotonic()
        self.samples: list[tuple[float, int]] = []
        self.minutes: list[dict] = []
        self._next = self.t0 + minute_s
        self._late0 = 0
        self._hist0 = server.latency.snapshot()

    def on_second(self, status: dict) -> None:
        now = time.monotonic()
        self.samples.append((now - self.t0, rss_bytes()))
        if now >= self._next:
            self._next += self.minute_s
            self._close_minute(status)

    def _close_minute(self, status: dict) -> None:
        late = self.emulator.counters["late"]
        lat = self.server.latency
        self.minutes.append({"minute": len(self.minutes) + 1, "late_packets": late - self._late0,
                             "reply_p99_us": lat.since(self._hist0).percentiles((99,)).get("p99_us"),
                             "rss_mb": self.samples[-1][1] / 2**20 if self.samples else None,
                             "trials_done": len(status["task"]["trials"])})
        self._late0, self._hist0 = late, lat.snapshot()

    def rss_slope_kb_per_s(self, warmup_s: float) -> float:
        pts = np.array([(t, r) for t, r in self.samples if t >= warmup_s], dtype=float)
        if len(pts) < 10:
            return math.nan
        slope = np.polyfit(pts[:, 0], pts[:, 1], 1)[0]
        return float(slope / 1e3)


def run(scenario: Scenario, transfer: TransferSettings, minutes: float, period: CommandPeriod,
        progress=None) -> dict:
    """The loopback for ``minutes`` (as many trials as fit): PASS when every trial was done with
    no fault and memory grew at most 10 kB/s after the warm-up."""
    import asyncio

    from ..lab.loopback import run_loopback

    settle_s, return_s = 0.5, 1.0
    trials = max(1, math.ceil(minutes * 60.0 / (settle_s + scenario.trial_duration_s + return_s)))
    monitors: list[SoakMonitor] = []

    def monitor(server, emu):
        monitors.append(SoakMonitor(server, emu))
        return monitors[-1]

    if progress:
        progress(f"rthshil bench soak: {trials} trials of {scenario.name} on the {transfer.actuator}, "
                 f"about {minutes:g} min")
    result = asyncio.run(run_loopback(scenario, transfer, trials, period, settle_s=settle_s, return_s=return_s,
                                      monitor=monitor))
    d = result.as_dict()
    mon = monitors[0]
    warmup_s = 60.0 if minutes > 2 else 10.0
    slope = mon.rss_slope_kb_per_s(warmup_s)
    done = [t for t in d["trials"] if t["learned"]]
    ok = len(done) == trials and d["fault"] is None and not (slope > 10.0)
    return {
        "benchmark": "soak: the fully emulated loopback for minutes, memory and link per minute",
        "minutes": minutes, "trials_planned": trials, "trials_done": len(done),
        "trials_repeated": sum(t["repeated"] for t in d["trials"]), "fault": d["fault"],
        "rss_start_mb": mon.samples[0][1] / 2**20 if mon.samples else None,
        "rss_end_mb": mon.samples[-1][1] / 2**20 if mon.samples else None,
        "rss_slope_after_warmup_kb_per_s": slope, "warmup_s": warmup_s, "target_rss_slope_kb_per_s": 10.0,
        "per_minute": mon.minutes, "late_packets": d["late_packets"], "rsi_timeouts": d["rsi_timeouts"],
        "latency": d["latency"], "force_age_us": d["server"]["task"]["force_age_us"],
        "e_rms_rel_first_last": [d["trials"][0]["e_rms_rel"], d["trials"][-1]["e_rms_rel"]],
        "verdict": "PASS" if ok else "FAIL",
    }
