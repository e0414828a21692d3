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

import itertools
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from rsi_emulator.emulator import Emulator

from ..base.config import ConfigError
from ..control.record import RecordWriter
from ..model.multiscenario import MultiAxisScenario
from ..model.period import DEFAULT_PERIOD, CommandPeriod
from ..model.refcache import cached_reference
from ..model.scenario import Scenario, at_command_period
from ..rsi.listener import Listener
from ..rsi.rths import RthsTask
from ..rsi.server import RsiServer
from ..rsi.settings import ForceChannel, TrialHealth
from ..studies.multivirtual import MultiAxisCampaign
from ..studies.virtual import CampaignResult
from ..transfer.registry import actuator_kind
from ..transfer.settings import TransferSettings
from .emulated import EmulatedLab, LoopbackFault, cut_short

_channels = itertools.count()


@dataclass
class LoopbackResult:
    campaign: CampaignResult | MultiAxisCampaign
    late_per_trial: list[int]
    latency_p99_per_trial_us: list[float]
    server: dict
    emulator: dict
    sensor: dict
    cycle_ms: float = DEFAULT_PERIOD.cycle_ms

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
            # ticks the host held the emulated controller past by more than half a cycle (resumed from there)
            "emulator_overruns": em["counters"]["overruns"],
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
        self._mark(self.task.results_made)  # every drain: not closing a trial still closing in parts

    def stop(self) -> None:
        self._mark(self.task.results)  # the run's end: the last trial closed

    def _mark(self, results) -> None:
        while len(self.late) < len(results):
            late = self.emulator.counters["late"]
            self.late.append(late - self._late0)
            self.p99_us.append(self.server.latency.since(self._hist0).percentiles((99,)).get("p99_us", np.nan))
            self._late0, self._hist0 = late, self.server.latency.snapshot()
            if self.progress:
                r = results[len(self.late) - 1]
                self.progress(r, extra=f"  late {self.late[-1]}  reply p99 {self.p99_us[-1]:.0f} us")


# The loopback runs on a laptop, not a real-time host: the force-age rule is sized to what such a
# host shows (docs/loopback.md, "A main job that survives a loaded laptop"): a sample 150 ms old
# spoils the trial, as does a share of late cycles or stale forces past TrialHealth's; it is
# aborted and run again, up to as many times as the campaign has trials.
LOOPBACK_FORCE_FAULT_S = 0.15


def loopback_transfer(scenario: Scenario | MultiAxisScenario, actuator: str | None, delay_s: float | None,
                      motion_model: str | None, period: CommandPeriod, space: str = "cartesian") -> TransferSettings:
    """The emulated transfer system of a loopback: the scenario's ``[transfer]`` with what the
    command line gives instead (default actuator: the KR16), checked against the cycle. With no
    delay given anywhere it is 10 ms each side, or one cycle where that is longer (12 ms at
    ``#IPO``): the controller uses a reply at its next cycle at the earliest."""
    given = delay_s is not None or scenario.transfer.pre_delay_s is not None
    if not given:
        delay_s = max(0.010, period.cycle_s)
    transfer = TransferSettings.of_defaults(scenario.transfer, actuator, delay_s, motion_model, default_actuator="kr16")
    if not transfer.pre_delay_s >= period.cycle_s:
        source = "--delay-ms" if scenario.transfer.pre_delay_s is None else "transfer.pre_delay_s (or --delay-ms)"
        raise ConfigError(f"the pre-processing delay ({source}) must be at least one cycle ({period.cycle_ms:g} ms): "
                          f"the controller uses a reply at its next cycle, got {transfer.pre_delay_s * 1e3:g}")
    if space == "axis" and not actuator_kind(transfer.actuator).arm:
        raise ConfigError(f"--space axis moves joints: --actuator {transfer.actuator} has none (use kr16 or irb120)")
    return transfer


async def run_loopback(scenario: Scenario, transfer: TransferSettings, trials: int = 20,
                       period: CommandPeriod = DEFAULT_PERIOD, record: str | None = None, settle_s: float = 0.5,
                       return_s: float = 1.0, progress=None, timeout: int = 100, force: ForceChannel | None = None,
                       monitor: Callable[[RsiServer, Emulator], Listener] | None = None,
                       space: str = "cartesian", health: TrialHealth = TrialHealth(),
                       touch_off: bool = False) -> LoopbackResult:
    """Trials of ``scenario`` on the emulated ``transfer`` system (its actuator, its delays each side
    and the KR C4's imperfections) at the command ``period`` (the RSI cycle).

    ``monitor(server, emulator)`` builds one more listener (``rthshil bench soak``'s).
    ``space="axis"``: the link carries axis corrections (AK), the PC turns the interface's
    command into joint offsets by the arm's inverse kinematics, the emulator moves the joints.
    ``touch_off``: the server probes for the emulated specimen first (as against a real cell)."""
    scenario = transfer.applied_to(scenario)
    lab = EmulatedLab(transfer, period, space, timeout)
    force = force or ForceChannel(component=2, offset_n=scenario.static_interface_force_n,
                                  fault_after_s=LOOPBACK_FORCE_FAULT_S, max_repeats=trials)
    at_period = at_command_period(scenario, period)
    ref = cached_reference(at_period) if scenario.has_reference else None
    task = RthsTask(scenario, lab.sensor, trials, settle_s, return_s, force, period=period, space=space,
                    arm=transfer.actuator, health=health, touch_off=touch_off, reference=ref)
    marks: list[TrialMarks] = []

    def listeners(server: RsiServer, emu: Emulator) -> list[Listener]:
        marks.append(TrialMarks(task, server, emu, progress))
        return marks + ([RecordWriter(record)] if record else []) + ([monitor(server, emu)] if monitor else [])

    t_wall = time.perf_counter()
    run = await lab.run(task, task.scenario, listeners, stop_when=lambda: task.fault is not None)
    server, server_summary, emu_summary = run.server, run.server_summary, run.emulator_summary
    driver = task.driver
    if driver.first_record is None or driver.last_record is None:
        fault = LoopbackFault(f"the loopback ran no trial: {task.fault or server.fault or emu_summary.get('stop')}")
        fault.summary = {"mode": "loopback", "fault": str(fault), "trials": [], "server": server_summary,
                         "emulator": emu_summary, "sensor": run.sensor_summary,
                         "touch_off": None if driver.touch_off is None else driver.touch_off.summary()}
        raise fault
    campaign = CampaignResult(
        scenario.name, transfer,
        list(driver.results), driver.last_record, driver.first_record, ref,
        simulated_s=sum(r.simulated_s for r in driver.results),
        wall_s=time.perf_counter() - t_wall, diverged=any(not (r.stable or r.repeated) for r in driver.results),
        fault=task.fault or server.fault or cut_short(driver.finished, emu_summary),
        compensator=driver.loop.compensator.summary(),
        ilc_decisions=None if driver.loop.tuner is None else list(driver.loop.tuner.decisions),
        touch_off=None if driver.touch_off is None else driver.touch_off.summary())
    return LoopbackResult(campaign, marks[0].late, marks[0].p99_us, server_summary, emu_summary, run.sensor_summary,
                          period.cycle_ms)


__all__ = ["LoopbackFault", "LoopbackResult", "run_loopback"]
