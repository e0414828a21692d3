"""``rthshil site``: one run of the experimental site, from the first cycle to the client's DIE.

:func:`run_site` builds the core (:class:`~rthshil.control.site.SiteCore`), the RSI task that
moves the robot with it (:class:`~rthshil.rsi.site.SiteTask`) and the listener the OpenSees or
OpenFresco client connects to (:class:`~rthshil.site.listener.SiteListener`), behind either lab:

* ``emulated``: the emulator and the simulated sensor in this process
  (:class:`~rthshil.lab.emulated.EmulatedLab`, as ``loopback`` runs them);
* ``rsi``: the RSI server for a real KR C4 and the cell's sensor, from the cell's configuration
  (:class:`~rthshil.rsi.settings.ServeConfig`, as ``serve`` runs them).

The robot first rests (its force taken as zero) and, without a configured stiffness, probes it;
one client session follows. It ends with DIE (exit 0) or with a fault: a refused trial, a message
that does not fit, a client gone or silent, no client within ``wait_s``, a dead sensor, a lost
robot link (exit 1); the robot is held where it is. The summary holds it all.
"""

from __future__ import annotations

import asyncio
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable

from ..control.record import RecordWriter
from ..control.site import Mode, SiteCore
from ..lab.emulated import EmulatedLab
from ..model.period import CommandPeriod
from ..model.scenario import Scenario, at_command_period
from ..rsi.forcesource import open_force_source
from ..rsi.listener import Listener
from ..rsi.runner import ServerRunner
from ..rsi.server import RsiServer, require_channels
from ..rsi.settings import ForceChannel, Limits, ServeConfig
from ..rsi.site import SiteTask
from ..transfer.settings import TransferSettings
from .channel import Channel
from .listener import SiteListener
from .session import ActorSession, GenericClientSession, Session

# The emulated lab's sensor answers from a thread of this process; a sample older than this is a
# dead sensor (the loopback's rule, docs/loopback.md)
EMULATED_FORCE_FAULT_S = 0.15


@dataclass(frozen=True)
class SiteRun:
    """What one ``site`` run is, beside the scenario and the lab."""

    protocol: str  # generic-client | actor
    transport: str  # tcp | udp
    host: str
    port: int
    client_ip: str
    mode: Mode
    wait_s: float  # for the client to connect
    record: str | None = None


class SiteSupervisor:
    """Listens, admits the one session, and ends the run when it ends."""

    def __init__(self, run: SiteRun, core: SiteCore, task: SiteTask, announce: Callable[[str], None]):
        self.run, self.core, self.task, self.announce = run, core, task, announce
        self.listener: SiteListener | None = None
        self.port: int | None = None
        self.ended: str | None = None
        self.fault: str | None = None
        self._task: asyncio.Task | None = None

    def start(self) -> None:
        self._task = asyncio.ensure_future(self._supervise())

    def _session(self, channel: Channel, udp: bool) -> Session:
        s, task = self.core.settings, self.task
        kwargs: dict[str, Any] = {"silent_after_s": s.silent_after_s, "reading_timeout_s": s.slow.settle_timeout_s
                                  * (s.slow.corrections + 2) + 30.0}
        cls = ActorSession if self.run.protocol == "actor" else GenericClientSession
        return cls(self.core, channel, task.axis_force_now, udp=udp, **kwargs)

    async def _supervise(self) -> None:
        run = self.run
        self.listener = SiteListener(run.transport, run.host, run.port, run.client_ip, self._session)
        try:
            self.port = await self.listener.start()
        except OSError as exc:
            self._end(f"cannot listen on {run.host}:{run.port}: {exc}")
            return
        self.announce(f"rthshil site: {run.protocol} over {run.transport.upper()} on {run.host}:{self.port}, "
                      f"client {run.client_ip}, {run.mode} mode")
        try:
            deadline = time.monotonic() + run.wait_s
            while self.listener.sessions == 0:
                if self.core.phase == "done" or self.task.fault is not None:
                    self._end(self.task.fault or "the site stopped before a client connected")
                    return
                if time.monotonic() > deadline:
                    self._end(f"no client connected within {run.wait_s:g} s")
                    return
                await asyncio.sleep(0.05)
            report = await self.listener.done
            self._end(None if report.ended == "DIE" else (report.reason or report.ended))
        finally:
            self.listener.close()

    def _end(self, fault: str | None) -> None:
        self.ended = "DIE" if fault is None else "fault"
        if fault is not None and self.fault is None:
            self.fault = fault
            self.core.hold(fault)
        self.core.finish()

    def ended_by(self, server_summary: dict) -> None:
        """The lab stopped before the session did (SIGINT or SIGTERM, the robot gone, the emulator
        stopped): that is the run's fault, the robot held where it was."""
        if self.core.phase != "done":
            why = server_summary.get("ended") or "the lab stopped"
            self._end(f"the run ended before the client's DIE: {why}" if why != "interrupted"
                      else "interrupted by the operator (SIGINT or SIGTERM) before the client's DIE")

    def close(self) -> None:
        if self._task is not None and not self._task.done():
            self._task.cancel()
        if self.listener is not None:
            self.listener.close()

    def summary(self) -> dict:
        return {"listen": f"{self.run.host}:{self.port}", "ended": self.ended,
                **(self.listener.summary() if self.listener is not None else {})}


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def site_summary(run: SiteRun, lab: str, scenario: Scenario, core: SiteCore, task: SiteTask, sup: SiteSupervisor,
                 server_summary: dict, extra: dict) -> dict:
    """The run's JSON: ``fault`` is its first cause, ``faults`` all of them in order."""
    # the core's fault is the first reason the robot was held (each of the others holds it through
    # the core); what followed from it (the robot stopped, the client's session cut) comes after
    faults = [f for f in (core.fault, sup.fault, task.fault, server_summary.get("fault")) if f]
    fault = faults[0] if faults else None
    return {"mode": "site", "protocol": run.protocol, "transport": run.transport, "lab": lab,
            "site_mode": run.mode, "scenario": scenario.name, "specimen": scenario.specimen.model,
            "fault": fault, "faults": list(dict.fromkeys(faults)), "ended": sup.ended,
            "late_steps": core.predictor.late_steps if core.predictor is not None else 0,
            "refused_trials": sum(core.refused.values()),
            "site": core.summary(), "client": sup.summary(), "task": task.summary(), "server": server_summary,
            "record": run.record, **extra}


async def run_emulated_site(scenario: Scenario, transfer: TransferSettings, run: SiteRun, period: CommandPeriod,
                            limits: Limits = Limits(), announce: Callable[[str], None] = _stderr,
                            monitor: Callable[[RsiServer], Listener] | None = None) -> dict:
    """The site with the emulated lab behind it (the scenario's specimen, the transfer's robot)."""
    scenario = transfer.applied_to(scenario)
    site = scenario.site
    lead = site.realtime.lead_s if site.realtime.lead_s is not None else transfer.pre_delay_s
    core = SiteCore(site, run.mode, period.cycle_s, limits.max_step_mm * 1e-3, lead)
    lab = EmulatedLab(transfer, period, limits=limits)
    force = ForceChannel(component=2, offset_n=scenario.static_interface_force_n, fault_after_s=EMULATED_FORCE_FAULT_S)
    task = SiteTask(core, lab.sensor, force)
    sup = SiteSupervisor(run, core, task, announce)

    def listeners(server: RsiServer, emu) -> list[Listener]:
        return ([RecordWriter(run.record)] if run.record else []) + ([monitor(server)] if monitor else [])

    try:
        out = await lab.run(task, at_command_period(scenario, period), listeners, stop_when=lambda: core.phase == "done",
                            on_started=lambda server, emu: sup.start(), handle_signals=True)
    finally:
        sup.close()
    sup.ended_by(out.server_summary)
    return site_summary(run, "emulated", scenario, core, task, sup, out.server_summary,
                        {"transfer": {"actuator": transfer.actuator, "pre_delay_s": transfer.pre_delay_s,
                                      "post_delay_s": transfer.post_delay_s},
                         "emulator": out.emulator_summary, "sensor": out.sensor_summary})


async def run_rsi_site(scenario: Scenario, cfg: ServeConfig, eth, robot: str, rsi_host: str, rsi_port: int,
                       run: SiteRun, can: str | None = None, announce: Callable[[str], None] = _stderr,
                       monitor: Callable[[RsiServer], Listener] | None = None) -> dict:
    """The site with a real KR C4 (the RSI server on ``rsi_host:rsi_port``) and the cell's sensor."""
    require_channels(eth, "site", SiteTask.needs)
    site = scenario.site
    period = cfg.server.period
    lead = site.realtime.lead_s if site.realtime.lead_s is not None else 0.0
    core = SiteCore(site, run.mode, period.cycle_s, cfg.limits.max_step_mm * 1e-3, lead)
    sensor = open_force_source(cfg.sensor.vendor, cfg.sensor.spec(can))
    task = SiteTask(core, sensor, cfg.sensor.force)
    sup = SiteSupervisor(run, core, task, announce)
    srv = cfg.server
    runner: ServerRunner | None = None
    try:
        await sensor.start()
        if cfg.sensor.tare_samples:
            await sensor.tare(cfg.sensor.tare_samples)
        server = RsiServer(eth, task, robot, cfg.limits, period, srv.watchdog_ms * 1e-3, srv.message)
        listeners: list[Listener] = ([RecordWriter(run.record)] if run.record else []) + (
            [monitor(server)] if monitor else [])
        runner = ServerRunner(server, rsi_host, rsi_port, listeners, device=srv.interface, handle_signals=True)
        bound = await runner.start()
        announce(f"rthshil site: RSI server on {rsi_host}:{bound} for the robot {robot}, cycle {period.cycle_ms:g} ms")
        sup.start()
        server_summary = await runner.run(stop_when=lambda: core.phase == "done")
    finally:
        sup.close()
        if runner is not None:
            runner.close()
        await sensor.stop()
    sup.ended_by(server_summary)
    return site_summary(run, "rsi", scenario, core, task, sup, server_summary, {"sensor": sensor.summary()})


__all__ = ["SiteRun", "SiteSupervisor", "run_emulated_site", "run_rsi_site", "site_summary"]
