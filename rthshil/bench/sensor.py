"""``rthshil bench sensor``: what the emulated lab's force sensor costs its event loop.

The simulated sensor (:class:`ftsensor.SimulatedSensor`, answering from the loop) and the driver
(:class:`ftsensor.FTSensor`, polling at 1 kHz through ``can.Notifier``) on one event loop over
:class:`ftsensor.selectable.SelectableVirtualBus`, as :class:`rthshil.lab.emulated.EmulatedLab`
runs them beside the RSI server and the emulated robot. Reported: the polls made and answered,
the process's CPU time per poll (both ends of the bus: on a real cell only the driver's half
runs on the PC), its share of one core, the driver's request-to-reply latency, and the polls'
grid: the intervals between the instants requests left (the driver's history, up to its last
8192), 1 ms each when every poll leaves at its slot.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import time

import numpy as np

from ftsensor import FTSensor, SimulatedSensor
from ftsensor.selectable import SelectableVirtualBus

from ..base.stats import percentiles

_channels = itertools.count()
WRENCH = (1.5, -2.0, 40.0, 0.1, -0.05, 0.2)  # N, N m: a steady load (the cost does not depend on it)


async def measure(duration_s: float) -> dict:
    """Poll for ``duration_s`` (s) after the driver has started and read the sensor's identity."""
    channel = f"rthshil-bench-sensor-{next(_channels)}"
    bus = SelectableVirtualBus(channel)
    device = SelectableVirtualBus(channel, preserve_timestamps=True)
    sim = SimulatedSensor(device, wrench=lambda: WRENCH)
    sim.serve_on(asyncio.get_running_loop())
    driver = FTSensor(bus)
    try:
        try:
            await driver.start()
        except TimeoutError as exc:  # a starved host, or a sensor that does not answer
            return {"fault": f"the simulated sensor did not answer at the start ({exc})", "polls": 0}
        await asyncio.sleep(0.2)  # the schedule settled
        before = dict(driver.counters)
        cpu0, wall0 = time.process_time(), time.monotonic()
        await asyncio.sleep(duration_s)
        cpu1, wall1 = time.process_time(), time.monotonic()
        after = dict(driver.counters)
        latency = driver.latency_percentiles()
        sent = np.array([sample.t for sample in driver.samples(after["polls"] - before["polls"])])
    finally:
        await driver.stop()
        sim.stop()
        bus.shutdown()
        device.shutdown()
    polls = after["polls"] - before["polls"]
    counts = {k: after[k] - before.get(k, 0) for k in after}
    cpu_s, wall_s = cpu1 - cpu0, wall1 - wall0
    return {"duration_s": round(wall_s, 3), "polls": polls, "polls_per_s": round(polls / wall_s, 1),
            "cpu_us_per_poll": round(cpu_s / polls * 1e6, 1) if polls else math.nan,
            "core_share": round(cpu_s / wall_s, 3), "counters": counts,
            "latency": latency,
            "poll_interval_ms": percentiles(np.diff(sent), qs=(1, 10, 50, 90, 99), unit="ms", scale=1e3)}


def run(duration_s: float, repeat: int) -> dict:
    """``repeat`` runs of ``duration_s`` (s); each, and the median CPU per poll over the runs that
    polled (None if none did; ``faults`` says why)."""
    runs = [asyncio.run(measure(duration_s)) for _ in range(repeat)]
    good = [r for r in runs if "fault" not in r and r["polls"]]
    return {"benchmark": "sensor", "runs": runs, "faults": [r["fault"] for r in runs if "fault" in r],
            "cpu_us_per_poll_median": float(np.median([r["cpu_us_per_poll"] for r in good])) if good else None,
            "core_share_median": float(np.median([r["core_share"] for r in good])) if good else None}
