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

import numpy as np

from ..base.config import ConfigError
from ..control.multirecord import server_columns, server_formats
from ..control.record import RecordWriter
from ..model.multiscenario import MultiAxisScenario
from ..model.period import CommandPeriod
from ..model.reference import ReferenceSolution
from ..model.scenario import Scenario
from ..protocol.ethernet import EthernetConfig
from . import realtime
from .forcesource import open_force_source
from .listener import Listener
from .multirths import RKORR, MultiAxisRthsTask, at_period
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
    scenario: Scenario | MultiAxisScenario | None = None  # rths (several axes: the multi-axis task)
    trials: int | None = None  # rths (default: the configuration's)
    duration_s: float | None = None
    record: str | None = None  # rths: default a file in the configuration's record_dir
    can: str | None = None  # INTERFACE:CHANNEL of the sensor instead of the configuration's
    axes: tuple[str, ...] = ()  # sine in joint space on these axes
    touch_off: bool | None = None  # rths: the touch-off first (default: the configuration's)


def check(cfg: ServeConfig, run: ServeRun) -> None:
    """Before the sensor is opened: a task that cannot correct through this Ethernet config stops."""
    if run.task == "rths" and isinstance(run.scenario, MultiAxisScenario):
        sc = run.scenario
        if run.ethernet.correction_space() == "axis":
            raise ConfigError("a multi-axis scenario corrects the Cartesian pose (RKorr): the Ethernet config "
                              "carries axis corrections (AK)")
        require_channels(run.ethernet, "rths", tuple(RKORR[a] for a in sc.axes))
        if run.touch_off or (run.touch_off is None and cfg.experiment.touch_off):
            raise ConfigError("the touch-off probes one axis: not for a multi-axis scenario")
        _check_limits(cfg, sc)
        comp = sc.compensator
        if comp.kind != "none" and comp.delay_s is None:
            raise ConfigError(f"compensator.kind = '{comp.kind}' against a real KR C4 needs the delay to compensate: "
                              "measure the link with rthshil bench latency --target ROBOT and set compensator.delay_s")
        return
    if run.task == "rths":
        space = run.ethernet.correction_space()
        require_channels(run.ethernet, "rths", RthsTask.AXIS_NEEDS if space == "axis" else RthsTask.needs)
        sc = run.scenario
        assert isinstance(sc, Scenario)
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


def _check_limits(cfg: ServeConfig, scenario: MultiAxisScenario) -> None:
    """A multi-axis scenario whose reference moves an axis beyond the server's limits stops here
    (its corrections would be bounded, the run spoiled)."""
    from ..model.axes import TO_BOUNDARY, is_rotation
    from ..model.refcache import cached_multi_axis_reference

    ref = cached_multi_axis_reference(scenario)
    for j, axis in enumerate(scenario.axes):
        peak = float(np.max(np.abs(ref.z[:, j] - scenario.z0[j]))) * TO_BOUNDARY[axis]
        limit = cfg.limits.max_rotation_deg if is_rotation(axis) else cfg.limits.max_translation_mm
        if peak > limit:
            unit = "deg" if is_rotation(axis) else "mm"
            raise ConfigError(f"the scenario's reference moves {axis} by {peak:.3g} {unit}, beyond the server's "
                              f"limit of {limit:g} {unit} ([limits])")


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
        if sensor is not None and isinstance(run.scenario, MultiAxisScenario):
            from ..model.refcache import cached_multi_axis_reference

            task = MultiAxisRthsTask(run.scenario, sensor, run.trials or cfg.experiment.trials,
                                     cfg.experiment.settle_s, cfg.experiment.return_s, cfg.sensor.force,
                                     period=period, health=cfg.experiment.health,
                                     reference=cached_multi_axis_reference(at_period(run.scenario, period)))
        elif sensor is not None:
            assert isinstance(run.scenario, Scenario)
            task = RthsTask(run.scenario, sensor, run.trials or cfg.experiment.trials, cfg.experiment.settle_s,
                            cfg.experiment.return_s, cfg.sensor.force, period=period,
                            space=run.ethernet.correction_space(), arm=cfg.experiment.arm,
                            health=cfg.experiment.health,
                            touch_off=run.touch_off if run.touch_off is not None else cfg.experiment.touch_off,
                            reference=trial_reference(run.scenario, period))
        record = run.record or (str(cfg.path(srv.record_dir) / f"serve-{run.task}-{time.strftime('%Y%m%d-%H%M%S')}.csv")
                                if run.task == "rths" else None)
        server = RsiServer(run.ethernet, task, run.robot, cfg.limits, period, srv.watchdog_ms * 1e-3, srv.message)
        listeners: list[Listener] = []
        if record and isinstance(task, MultiAxisRthsTask):  # a column per axis
            listeners.append(RecordWriter(record, server_columns(task.axes), server_formats(task.axes)))
        elif record:
            listeners.append(RecordWriter(record))
        if monitor is not None:
            from ..model.refcache import reference_at_command_period

            ref = (reference_at_command_period(task.scenario)
                   if isinstance(task, RthsTask) and not isinstance(task, MultiAxisRthsTask) else None)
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
