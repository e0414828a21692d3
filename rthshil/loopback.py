"""The fully emulated RTHS experiment: server, emulator and sensor in one process.

``rthshil loopback`` joins three real components over real transports:

* the RSI server (:class:`~rthshil.rsi.server.RsiServer`, run by the one
  :class:`~rthshil.rsi.runner.ServerRunner`) with the ``rths`` task, the force from an
  :class:`ftsensor.FTSensor` driver;
* the KR C4 emulator (:class:`rsi_emulator.emulator.Emulator`) with its cell: the core's plant
  (pre-delay, robot model, specimen, post-delay), whose force feeds an
  :class:`ftsensor.SimulatedSensor`;
* RSI as UDP datagrams on 127.0.0.1 every cycle (4 or 12 ms), CAN on python-can's virtual bus
  at 1 kHz.

The physics is the core's, as in ``rthshil virtual``: the same trial driver, hybrid loop,
plant and specimen; the loopback only adds real timing (asyncio scheduling, sensor polling
phase, UDP). As a real lab does, the sensor is tared with the specimen hanging at rest and its
weight is added back (``offset_n = m_exp g``).
"""

from __future__ import annotations

import asyncio
import itertools
import time
from dataclasses import dataclass, replace
from typing import Callable

import can
import numpy as np

from ftsensor import FTSensor, SimulatedSensor
from rsi_emulator.emulator import Emulator, EmulatorSettings

from .krc4 import ControllerImperfections
from .refcache import cached_reference
from .rsi.cycle import DEFAULT_CYCLE_MS
from .rsi.ethernet import default_config_path, load_ethernet_config
from .rsi.listener import Listener
from .rsi.recorder import Recorder
from .rsi.runner import ServerRunner
from .rsi.server import RsiServer
from .rsi.tasks import ForceChannel, RthsTask
from .scenario import Scenario
from .virtual import CampaignResult, TransferSettings

_channels = itertools.count()


class LoopbackFault(RuntimeError):
    """The loopback could not run a trial (said in one line by the CLI); :attr:`summary` is what
    the run's parts reported (the CLI's JSON)."""

    summary: dict | None = None


@dataclass
class LoopbackResult:
    campaign: CampaignResult
    late_per_trial: list[int]
    latency_p99_per_trial_us: list[float]
    server: dict
    emulator: dict
    sensor: dict
    cycle_ms: float = DEFAULT_CYCLE_MS

    def as_dict(self) -> dict:
        out = self.campaign.as_dict()
        for t, late, p99 in zip(out["trials"], self.late_per_trial, self.latency_p99_per_trial_us):
            t["late_packets"] = late
            t["reply_latency_p99_us"] = p99
        em = self.emulator
        out.update({
            "mode": "loopback",
            "cycle_ms": self.cycle_ms,
            "late_packets": em["counters"]["late"],
            "rsi_timeouts": int("RSITimeout" in (em.get("stop") or "")),
            "latency": self.server["latency"],
            "server": self.server,
            "emulator": em,
            "sensor": self.sensor,
        })
        return out


class TrialMarks(Listener):
    """Late packets and reply p99 per trial, marked when each trial's result appears."""

    def __init__(self, task: RthsTask, server: RsiServer, emulator: Emulator, progress=None):
        self.task, self.server, self.emulator, self.progress = task, server, emulator, progress
        self.late: list[int] = []
        self.p99_us: list[float] = []
        self._late0 = 0
        self._hist0 = server.latency.snapshot()

    def on_rows(self, rows: np.ndarray) -> None:
        results = self.task.results
        while len(self.late) < len(results):
            late = self.emulator.counters["late"]
            self.late.append(late - self._late0)
            self.p99_us.append(self.server.latency.since(self._hist0).percentiles((99,)).get("p99_us", np.nan))
            self._late0, self._hist0 = late, self.server.latency.snapshot()
            if self.progress:
                r = results[len(self.late) - 1]
                self.progress(r, extra=f"  late {self.late[-1]}  reply p99 {self.p99_us[-1]:.0f} us")


# The loopback runs on a laptop, not a real-time host: the force-age rule is sized to what such a
# host shows (README, "A main job that survives a loaded laptop"): a sample 150 ms old spoils the
# trial, which is aborted and run again, up to a fifth of the campaign's trials (at least 3).
LOOPBACK_FORCE_FAULT_S = 0.15


async def run_loopback(scenario: Scenario, actuator: str = "kr16", delay_ms: float = 10.0, trials: int = 20,
                       actuator_options: dict | None = None, record: str | None = None, settle_s: float = 0.5,
                       return_s: float = 1.0, progress=None, timeout: int = 100,
                       cycle_ms: float = DEFAULT_CYCLE_MS, force: ForceChannel | None = None,
                       monitor: Callable[[RsiServer, Emulator], Listener] | None = None,
                       space: str = "cartesian", post_delay_ms: float | None = None,
                       controller: ControllerImperfections | None = None) -> LoopbackResult:
    """``monitor(server, emulator)`` builds one more listener (``rthshil bench soak``'s).
    ``space="axis"``: the link carries axis corrections (AK), the PC turns the interface's
    command into joint offsets by the arm's inverse kinematics, the emulator moves the joints.
    ``delay_ms`` is the pre-processing delay, and the post-processing one too unless
    ``post_delay_ms`` is given; ``controller``: the emulated KR C4's imperfections."""
    post_ms = delay_ms if post_delay_ms is None else post_delay_ms
    controller = controller or ControllerImperfections()
    eth = load_ethernet_config(default_config_path(space))
    cycle_s = cycle_ms * 1e-3
    channel = f"rthshil-loopback-{next(_channels)}"
    bus, dev_bus = can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual", channel=channel)
    emu = Emulator(eth, EmulatorSettings(server=("127.0.0.1", 0), actuator=actuator,
                                         actuator_options=actuator_options or {}, pre_delay_ms=delay_ms,
                                         post_delay_ms=post_ms, timeout=timeout, cycle_ms=cycle_ms,
                                         controller=controller, seed=controller.seed + 1,
                                         loss=controller.datagram_loss),
                   scenario, status_stream=None)
    sim = SimulatedSensor(dev_bus, wrench=emu.wrench)
    sim.start()
    sensor = FTSensor(bus)
    t_wall = time.perf_counter()
    emu_task: asyncio.Task | None = None
    runner: ServerRunner | None = None
    try:
        await sensor.start()
        await sensor.tare(100)
        force = force or ForceChannel(component=2, offset_n=scenario.static_interface_force_n,
                                      fault_after_s=LOOPBACK_FORCE_FAULT_S, max_repeats=max(3, trials // 5))
        task = RthsTask(scenario, sensor, trials, settle_s, return_s, force, cycle_s=cycle_s, space=space,
                        arm=actuator)
        server = RsiServer(eth, task, "127.0.0.1", cycle_s=cycle_s)
        marks = TrialMarks(task, server, emu, progress)
        listeners = [marks] + ([Recorder(record)] if record else []) + ([monitor(server, emu)] if monitor else [])
        runner = ServerRunner(server, "127.0.0.1", 0, listeners, status_log=False)
        port = await runner.start()
        emu.s = replace(emu.s, server=("127.0.0.1", port))
        emu_task = asyncio.create_task(emu.run())
        server_summary = await runner.run(stop_when=lambda: task.fault is not None or emu_task.done(),
                                          stop_grace_s=0.1)
        emu.stop_requested = True
        emu_summary = await emu_task
    finally:
        if emu_task is not None and not emu_task.done():
            emu_task.cancel()
        if runner is not None:
            runner.close()
        await sensor.stop()
        sim.stop()
        bus.shutdown()
        dev_bus.shutdown()
    driver = task.driver
    if driver.first_record is None or driver.last_record is None:
        fault = LoopbackFault(f"the loopback ran no trial: {task.fault or server.fault or emu_summary.get('stop')}")
        fault.summary = {"mode": "loopback", "fault": str(fault), "trials": [], "server": server_summary,
                         "emulator": emu_summary, "sensor": sensor.summary()}
        raise fault
    ref = cached_reference(task.scenario) if task.scenario.numerical.opensees is None else None
    campaign = CampaignResult(
        scenario.name, TransferSettings(delay_ms * 1e-3, post_ms * 1e-3, actuator, actuator_options or {}, controller),
        list(driver.results), driver.last_record, driver.first_record, ref,
        simulated_s=sum(r.simulated_s for r in driver.results),
        wall_s=time.perf_counter() - t_wall, diverged=any(not (r.stable or r.repeated) for r in driver.results),
        fault=task.fault or server.fault, compensator=driver.loop.compensator.summary(),
        ilc_decisions=None if driver.loop.tuner is None else list(driver.loop.tuner.decisions))
    return LoopbackResult(campaign, marks.late, marks.p99_us, server_summary, emu_summary, sensor.summary(), cycle_ms)


__all__ = ["LoopbackFault", "LoopbackResult", "run_loopback"]
