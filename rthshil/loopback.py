"""The fully emulated RTHS experiment: server, emulator and sensor in one process.

``rthshil loopback`` joins three real components over real transports:

* the RSI server (:class:`~rthshil.rsi.server.RsiServer`) running the ``rths`` task, with the
  force from an :class:`ftsensor.FTSensor` driver;
* the KR C4 emulator (:class:`rsi_emulator.emulator.Emulator`) with its robot model, the
  pre- and post-processing delays and the specimen, whose force feeds an
  :class:`ftsensor.SimulatedSensor`;
* RSI as UDP datagrams on 127.0.0.1 every 4 ms, CAN on python-can's virtual bus at 1 kHz.

The physics is the core's, as in ``rthshil virtual``: the same HybridLoop, actuators, delays
and specimen; the loopback only adds real timing (asyncio scheduling, sensor polling phase,
UDP). As a real lab does, the sensor is tared with the specimen hanging at rest and its weight
is added back (``offset_n = m_exp g``).
"""

from __future__ import annotations

import asyncio
import itertools
import sys
import time
from dataclasses import dataclass

import can
import numpy as np

from ftsensor import FTSensor, SimulatedSensor
from rsi_emulator.emulator import Emulator, EmulatorSettings

from .reference import reference_solution
from .rsi.ethernet import load_ethernet_config
from .rsi.recorder import Recorder
from .rsi.server import RsiServer
from .rsi.tasks import ForceChannel, RthsTask
from .scenario import Scenario
from .virtual import CampaignResult, TransferSettings, TrialSummary, summarize_trial

_channels = itertools.count()


@dataclass
class LoopbackResult:
    campaign: CampaignResult
    late_per_trial: list[int]
    latency_p99_per_trial_us: list[float]
    server: dict
    emulator: dict
    sensor: dict

    def as_dict(self) -> dict:
        out = self.campaign.as_dict()
        for t, late, p99 in zip(out["trials"], self.late_per_trial, self.latency_p99_per_trial_us):
            t["late_packets"] = late
            t["reply_latency_p99_us"] = p99
        em = self.emulator
        out.update({
            "mode": "loopback",
            "late_packets": em["counters"]["late"],
            "rsi_timeouts": int("RSITimeout" in (em.get("stop") or "")),
            "latency": self.server["latency"],
            "server": self.server,
            "emulator": em,
            "sensor": self.sensor,
        })
        return out


def _p99(counts: np.ndarray) -> float:
    n = counts.sum()
    if n == 0:
        return float("nan")
    return float(np.searchsorted(np.cumsum(counts), 0.99 * n) + 1)


async def run_loopback(scenario: Scenario, actuator: str = "kr16", delay_ms: float = 10.0, trials: int = 20,
                       actuator_options: dict | None = None, record: str | None = None, settle_s: float = 0.5,
                       return_s: float = 1.0, progress=None, timeout: int = 100) -> LoopbackResult:
    eth = load_ethernet_config()
    channel = f"rthshil-loopback-{next(_channels)}"
    bus, dev_bus = can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual", channel=channel)
    emu = Emulator(eth, EmulatorSettings(server=("127.0.0.1", 0), actuator=actuator,
                                         actuator_options=actuator_options or {}, pre_delay_ms=delay_ms,
                                         post_delay_ms=delay_ms, timeout=timeout),
                   scenario, status_stream=open("/dev/null", "w"))
    sim = SimulatedSensor(dev_bus, wrench=emu.wrench)
    sim.start()
    sensor = FTSensor(bus)
    loop = asyncio.get_running_loop()
    transport = None
    recorder = Recorder(record) if record else None
    t_wall = time.perf_counter()
    late_marks: list[int] = []
    hist_marks: list[np.ndarray] = []
    try:
        await sensor.start()
        await sensor.tare(100)
        force = ForceChannel(component=2, offset_n=scenario.static_interface_force_n)
        task = RthsTask(scenario, sensor, trials, settle_s, return_s, force)
        server = RsiServer(eth, task, "127.0.0.1", recorder=recorder)
        transport, _ = await loop.create_datagram_endpoint(lambda: server, local_addr=("127.0.0.1", 0))
        port = transport.get_extra_info("sockname")[1]
        emu.s = EmulatorSettings(**{**emu.s.__dict__, "server": ("127.0.0.1", port)})
        server.freeze()
        emu_task = asyncio.create_task(emu.run())
        reported = 0
        last_late, last_hist = 0, server.latency.counts.copy()
        next_flush = time.monotonic() + 1.0
        while not (task.finished or task.fault or emu_task.done()):
            await asyncio.sleep(0.05)
            now = time.monotonic()
            server.check_watchdog(now)
            if recorder is not None and now >= next_flush:
                recorder.flush()
                next_flush += 1.0
            while reported < len(task.results):
                late = emu.counters["late"]
                hist = server.latency.counts.copy()
                late_marks.append(late - last_late)
                hist_marks.append(hist - last_hist)
                last_late, last_hist = late, hist
                r = task.results[reported]
                reported += 1
                if progress:
                    progress(f"trial {r.trial:3d}  e_rms_rel {r.e_rms_rel:.3e}  e_max {r.e_max_m:.2e} m  "
                             f"NPC max {r.npc_max_force_n:.3f} N, {r.npc_energy_j:.2e} J  "
                             f"late {late_marks[-1]}  reply p99 {_p99(hist_marks[-1]):.0f} us")
        emu.stop_requested = True
        emu_summary = await emu_task
    finally:
        if transport is not None:
            transport.close()
        if recorder is not None:
            recorder.close()
        await sensor.stop()
        sim.stop()
        bus.shutdown()
        dev_bus.shutdown()
    server.thaw()
    wall = time.perf_counter() - t_wall
    dt = scenario.solver.dt_s
    summaries: list[TrialSummary] = [
        summarize_trial(i + 1, rec, task.loop.z0, dt, task.loop.cycles, r.completed)
        for i, (rec, r) in enumerate(zip(task.records, task.results))]
    ref = reference_solution(scenario, method="LSODA", rtol=1e-8, atol=1e-10)
    if not task.records:
        raise RuntimeError(f"the loopback ran no trial: {task.fault or emu_summary.get('stop')}")
    campaign = CampaignResult(
        scenario.name, TransferSettings(delay_ms * 1e-3, delay_ms * 1e-3, actuator, actuator_options or {}),
        summaries, task.records[-1], task.records[0], ref,
        simulated_s=sum(r.steps_done for r in task.records) * dt, wall_s=wall,
        diverged=any(not s.stable for s in summaries), fault=task.fault or server.fault)
    return LoopbackResult(campaign, late_marks, [_p99(h) for h in hist_marks], server.summary(), emu_summary,
                          dict(sensor.counters) | {"latency": sensor.latency_percentiles()})


def print_line(text: str) -> None:
    print(text, file=sys.stderr, flush=True)
