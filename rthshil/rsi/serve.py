"""``rthshil serve``: one server run against a KR C4 (or the emulator), as a cell is set up.

:func:`serve` takes the cell's configuration (:class:`~rthshil.rsi.settings.ServeConfig`), opens
the force sensor for ``rths`` (tared), builds the task, the server and its listeners (the
record, a monitor), and runs it until the task finishes, a duration passes or SIGINT/SIGTERM.
Returns the run's summary.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace
from typing import Any, Callable

from ..base.config import ConfigError
from ..control.record import RecordWriter
from ..model.period import CommandPeriod
from ..model.reference import ReferenceSolution
from ..model.scenario import Scenario
from ..protocol.ethernet import EthernetConfig
from . import realtime
from .forcesource import open_force_source
from .listener import Listener
from .rths import RthsTask
from .runner import ServerRunner
from .server import RsiServer, require_channels
from .settings import ServeConfig
from .tasks import HoldTask, SineTask, Task


@dataclass(frozen=True)
class ServeRun:
    """What one ``serve`` run does, beside the cell's configuration."""

    task: str  # hold, sine, rths
    ethernet: EthernetConfig
    host: str
    port: int
    robot: str
    scenario: Scenario | None = None  # rths
    trials: int | None = None  # rths (default: the configuration's)
    duration_s: float | None = None
    record: str | None = None  # rths: default a file in the configuration's record_dir
    can: str | None = None  # INTERFACE:CHANNEL of the sensor instead of the configuration's
    axes: tuple[str, ...] = ()  # sine in joint space on these axes
    touch_off: bool | None = None  # rths: the touch-off first (default: the configuration's)


def check(cfg: ServeConfig, run: ServeRun) -> None:
    """Before the sensor is opened: a task that cannot correct through this Ethernet config stops."""
    if run.task == "rths":
        space = run.ethernet.correction_space()
        require_channels(run.ethernet, "rths", RthsTask.AXIS_NEEDS if space == "axis" else RthsTask.needs)
        sc = run.scenario
        assert sc is not None
        if run.touch_off if run.touch_off is not None else cfg.experiment.touch_off:
            t = sc.touch_off
            travel = t.max_travel_m if t.max_travel_m is not None else sc.y0 + t.margin_m
            if travel * 1e3 > cfg.limits.max_translation_mm:
                raise ConfigError(f"the touch-off may probe {travel * 1e3:g} mm down, beyond limits.max_translation_mm "
                                  f"= {cfg.limits.max_translation_mm:g}: lower touch_off.max_travel_m or check the "
                                  "scenario's gap")
        comp = sc.compensator
        if comp is not None and comp.kind != "none" and comp.delay_s is None:
            raise ConfigError(f"compensator.kind = '{comp.kind}' against a real KR C4 needs the delay to compensate: "
                              "measure the link with rthshil bench latency --target ROBOT and set compensator.delay_s "
                              "to it in the scenario file (--scenario)")


def trial_reference(scenario: Scenario, period: CommandPeriod) -> ReferenceSolution | None:
    """The reference solution every trial is judged against, or None (an OpenSees substructure has
    no monolithic model to solve)."""
    if not scenario.has_reference:
        return None
    from ..model.refcache import cached_reference
    from ..model.scenario import at_command_period

    return cached_reference(at_command_period(scenario, period))


async def serve(cfg: ServeConfig, run: ServeRun,
                monitor: Callable[[RsiServer, str, Any], Listener] | None = None) -> dict:
    """The run; ``monitor(server, title, reference)`` builds the monitor's listener."""
    report = realtime.apply(cfg.realtime.priority, cfg.realtime.cpus, cfg.realtime.lock_memory)
    srv = cfg.server
    period = srv.period
    sensor = None
    task: Task
    if run.task == "hold":
        task = HoldTask(run.duration_s)
    elif run.task == "sine":
        sine = replace(cfg.sine, axes=run.axes) if run.axes else cfg.sine
        task = SineTask(sine)
    else:
        sensor = open_force_source(cfg.sensor.vendor, cfg.sensor.spec(run.can))
    try:
        if sensor is not None:
            await sensor.start()
            if cfg.sensor.tare_samples:
                await sensor.tare(cfg.sensor.tare_samples)
            assert run.scenario is not None
            task = RthsTask(run.scenario, sensor, run.trials or cfg.experiment.trials, cfg.experiment.settle_s,
                            cfg.experiment.return_s, cfg.sensor.force, period=period,
                            space=run.ethernet.correction_space(), arm=cfg.experiment.arm,
                            health=cfg.experiment.health,
                            touch_off=run.touch_off if run.touch_off is not None else cfg.experiment.touch_off,
                            reference=trial_reference(run.scenario, period))
        record = run.record or (str(cfg.path(srv.record_dir) / f"serve-{run.task}-{time.strftime('%Y%m%d-%H%M%S')}.csv")
                                if run.task == "rths" else None)
        server = RsiServer(run.ethernet, task, run.robot, cfg.limits, period, srv.watchdog_ms * 1e-3, srv.message)
        listeners: list[Listener] = [RecordWriter(record)] if record else []
        if monitor is not None:
            from ..model.refcache import reference_at_command_period

            ref = reference_at_command_period(task.scenario) if isinstance(task, RthsTask) else None
            listeners.append(monitor(server, run.scenario.name if run.scenario else run.task, ref))
        runner = ServerRunner(server, run.host, run.port, listeners, device=srv.interface, handle_signals=True)
        bound = await runner.start()
        print(f"rthshil serve: task {run.task} on {run.host}:{bound}, robot {run.robot}, cycle {period.cycle_ms:g} ms, "
              f"SENTYPE {run.ethernet.sentype}, Ethernet config {run.ethernet.path}", file=sys.stderr, flush=True)
        summary = await runner.run(run.duration_s)
        summary["interrupted"] = summary["ended"] == "interrupted"
        summary["record"] = record
    finally:
        if sensor is not None:
            await sensor.stop()
    if sensor is not None:
        summary["sensor"] = sensor.summary()
    summary["realtime"] = report
    return summary
