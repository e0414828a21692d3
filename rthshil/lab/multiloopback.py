"""The fully emulated multi-axis RTHS experiment: ``rthshil loopback`` on a multi-axis scenario.

The one-axis loopback's parts (:mod:`rthshil.lab.loopback`, :class:`~rthshil.lab.emulated.EmulatedLab`)
with the multi-axis ones: the server runs :class:`~rthshil.rsi.multirths.MultiAxisRthsTask`
(``RKorr`` on the scenario's axes), the emulator's cell hangs the multi-axis specimen from the
robot's whole flange pose, and the simulated sensor reads its six-axis wrench in the sensor's axes.
The physics is the core's, as in the multi-axis ``virtual``: the same loop, driver and specimen.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from rsi_emulator.emulator import Emulator

from ..control.multirecord import server_columns, server_formats
from ..control.record import RecordWriter
from ..model.axes import is_rotation
from ..model.multireference import MultiAxisReference
from ..model.multiscenario import MultiAxisScenario
from ..model.period import DEFAULT_PERIOD, CommandPeriod
from ..model.refcache import cached_multi_axis_reference
from ..rsi.listener import Listener
from ..rsi.multirths import MultiAxisRthsTask, at_period
from ..rsi.server import RsiServer
from ..rsi.settings import ForceChannel, TrialHealth
from ..studies.multivirtual import MultiAxisCampaign, ilc_decisions
from ..transfer.settings import TransferSettings
from .emulated import EmulatedLab, cut_short
from .loopback import LOOPBACK_FORCE_FAULT_S, LoopbackFault, LoopbackResult, TrialMarks

DEFAULT_RATING = (330.0, 30.0)  # N, N m: the simulated sensor's (ftsensor.simulated.default_calibration)


async def run_multi_axis_loopback(scenario: MultiAxisScenario, transfer: TransferSettings, trials: int = 20,
                                  period: CommandPeriod = DEFAULT_PERIOD, record: str | None = None,
                                  settle_s: float = 0.5, return_s: float = 1.0, progress=None, timeout: int = 100,
                                  health: TrialHealth = TrialHealth(), with_reference: bool = True,
                                  monitor: Callable[[RsiServer, Emulator], Listener] | None = None,
                                  force: ForceChannel | None = None) -> LoopbackResult:
    """Trials of a multi-axis ``scenario`` on the emulated ``transfer`` system at the RSI ``period``;
    ``force``: the sensor channel's sample-age rules (default: the one-axis loopback's)."""
    scenario = transfer.applied_to(scenario)
    sc = at_period(scenario, period)
    reference = cached_multi_axis_reference(sc)
    lab = EmulatedLab(transfer, period, "cartesian", timeout, sensor_range=sensor_rating(reference))
    force = force or ForceChannel(fault_after_s=LOOPBACK_FORCE_FAULT_S, max_repeats=trials)
    reference = reference if with_reference else None
    task = MultiAxisRthsTask(scenario, lab.sensor, trials, settle_s, return_s, force, period=period, health=health,
                             reference=reference)
    marks: list[TrialMarks] = []

    def listeners(server: RsiServer, emu: Emulator) -> list[Listener]:
        marks.append(TrialMarks(task, server, emu, progress))
        out: list[Listener] = list(marks)
        if record:
            out.append(RecordWriter(record, server_columns(sc.axes), server_formats(sc.axes)))
        if monitor:
            out.append(monitor(server, emu))
        return out

    t_wall = time.perf_counter()
    run = await lab.run(task, task.scenario, listeners, stop_when=lambda: task.fault is not None)  # type: ignore[arg-type]
    server, emu_summary = run.server, run.emulator_summary
    driver = task.driver
    if driver.last_record is None:
        fault = LoopbackFault(f"the loopback ran no trial: {task.fault or server.fault or emu_summary.get('stop')}")
        fault.summary = {"mode": "loopback", "fault": str(fault), "trials": [], "server": run.server_summary,
                         "emulator": emu_summary, "sensor": run.sensor_summary}
        raise fault
    mimo = task.loop.mimo  # type: ignore[union-attr]
    campaign = MultiAxisCampaign(
        scenario.name, scenario.axes, transfer, list(driver.results), driver.last_record,  # type: ignore[arg-type]
        sum(r.simulated_s for r in driver.results), time.perf_counter() - t_wall,
        any(not (r.stable or r.repeated) for r in driver.results),
        task.fault or server.fault or cut_short(driver.finished, emu_summary),
        mimo=None if mimo is None or mimo.loop is None else mimo.loop.summary(), ilc_coupling=scenario.ilc_coupling,
        extra={"uncommanded_axes": uncommanded(scenario.axes, emu_summary.get("max_offset")),
               **ilc_decisions(task.loop)})  # type: ignore[arg-type]
    return LoopbackResult(campaign, marks[0].late, marks[0].p99_us, run.server_summary, emu_summary,
                          run.sensor_summary, period.cycle_ms)


def sensor_rating(reference: MultiAxisReference) -> tuple[float, float] | None:
    """The emulated sensor's rated force and torque for a specimen: twice the reference's peak
    interface force and moment, never less than the default sensor's (330 N, 30 N m); None when the
    default sensor is enough. A real cell needs a sensor (and an arm) rated for as much."""
    f = np.abs(reference.force)
    rot = np.array([is_rotation(a) for a in reference.axes]) if reference.axes else np.zeros(f.shape[1], bool)
    force = 2.0 * float(np.max(f[:, ~rot], initial=0.0))
    torque = 2.0 * float(np.max(f[:, rot], initial=0.0))
    if force <= DEFAULT_RATING[0] and torque <= DEFAULT_RATING[1]:
        return None
    return max(force, DEFAULT_RATING[0]), max(torque, DEFAULT_RATING[1])


def uncommanded(axes: tuple[str, ...], max_offset: dict | None) -> dict[str, float] | None:
    """How far the flange moved on the axes the scenario does not command (mm, deg; the emulator's)."""
    if max_offset is None:
        return None
    units = {"x": "x_mm", "y": "y_mm", "z": "z_mm", "a": "a_deg", "b": "b_deg", "c": "c_deg"}
    return {key: float(max_offset[key]) for axis, key in units.items() if axis not in axes}
