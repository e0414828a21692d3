"""The emulated lab in one process: KR C4 emulator, simulated sensor and the RSI server running a task.

What ``rthshil loopback`` and ``rthshil site --lab emulated`` share: the emulator
(:class:`rsi_emulator.emulator.Emulator`, its cell the core's plant and specimen) over UDP on
127.0.0.1, a :class:`ftsensor.SimulatedSensor` reading the cell's force on python-can's virtual
bus, an :class:`ftsensor.FTSensor` driver polling it at 1 kHz, and the RSI server
(:class:`~rthshil.rsi.server.RsiServer` run by the :class:`~rthshil.rsi.runner.ServerRunner`)
with whatever task uses that driver. The driver is tared with the specimen at rest before the
server starts, as a real lab does.

Everything runs on one event loop, no thread of its own: the bus's two ends are
:class:`ftsensor.selectable.SelectableVirtualBus` (the driver's notifier reads its end on the loop,
as it reads SocketCAN in a real lab), and the simulated sensor answers from the loop
(:meth:`ftsensor.SimulatedSensor.serve_on`), each reply at its device's instant. With a thread
for each, every poll passed two threads waiting for the interpreter: about a quarter of a core at 1 kHz,
replies up to milliseconds late whenever the loop was busy, and on a loaded host force samples
stale enough to spoil trials (docs/loopback.md).
"""

from __future__ import annotations

import asyncio
import itertools
from dataclasses import dataclass
from typing import Callable

from ftsensor import FTSensor, PollingStopped, SimulatedSensor
from ftsensor.selectable import SelectableVirtualBus
from ftsensor.simulated import default_calibration
from rsi_emulator.emulator import Emulator, EmulatorSettings

from ..model.period import CommandPeriod
from ..model.scenario import Scenario
from ..protocol.ethernet import default_config_path, load_ethernet_config
from ..rsi.listener import Listener
from ..rsi.runner import ServerRunner
from ..rsi.server import RsiServer
from ..rsi.settings import Limits
from ..rsi.tasks import Task
from ..transfer.settings import TransferSettings

_channels = itertools.count()

# The simulated sensor's replies wait for the event loop, which runs the server's and the
# emulator's cycles too: beyond 2 ms (a real sensor's timeout) when the host holds the process
# off. Each of those would be a timeout and a 7 ms hole in the force samples; the driver waits
# 5 ms for them (docs/loopback.md).
SIMULATED_REPLY_TIMEOUT_S = 0.005


@dataclass
class LabRun:
    """What one run of the emulated lab reported."""

    server: RsiServer
    server_summary: dict
    emulator_summary: dict
    sensor_summary: dict


class EmulatedLab:
    """The lab for one run: build it, make the task with :attr:`sensor`, then :meth:`run` it once."""

    def __init__(self, transfer: TransferSettings, period: CommandPeriod, space: str = "cartesian",
                 timeout: int = 100, limits: Limits = Limits(), sensor_range: tuple[float, float] | None = None):
        """``sensor_range``: the simulated sensor's rated force (N) and torque (N m), when the
        specimen needs more than the default sensor's 330 N and 30 N m."""
        self.transfer = transfer
        self.sensor_range = sensor_range
        self.period = period
        self.limits = limits
        self.timeout = timeout
        self.eth = load_ethernet_config(default_config_path(space))
        channel = f"rthshil-emulated-lab-{next(_channels)}"
        self._bus = SelectableVirtualBus(channel)
        # the device's side keeps the simulated sensor's stamps (when each reply was on the bus): the
        # driver tells a late reply from the next one by them, however late the host lets it through
        self._dev_bus = SelectableVirtualBus(channel, preserve_timestamps=True)
        self.sensor = FTSensor(self._bus, reply_timeout_s=SIMULATED_REPLY_TIMEOUT_S)

    async def run(self, task: Task, cell_scenario: Scenario,
                  listeners: Callable[[RsiServer, Emulator], list[Listener]] = lambda s, e: [],
                  stop_when: Callable[[], bool] = lambda: False, tare_samples: int = 100,
                  on_started: Callable[[RsiServer, Emulator], None] | None = None,
                  handle_signals: bool | None = None) -> LabRun:
        """Run ``task`` against the emulated cell of ``cell_scenario`` until the task finishes,
        ``stop_when()``, the emulator stops or (``handle_signals``) SIGINT/SIGTERM; everything is
        closed on the way out."""
        t, c = self.transfer, self.transfer.controller
        emu = Emulator(self.eth, EmulatorSettings(server=("127.0.0.1", 0), actuator=t.actuator,
                                                  actuator_options=t.actuator_options,
                                                  pre_delay_s=t.pre_delay_s, post_delay_s=t.post_delay_s,
                                                  timeout=self.timeout, period=self.period, controller=c,
                                                  seed=c.seed + 1, loss=c.datagram_loss),
                       cell_scenario, status_stream=None)
        calibration = None if self.sensor_range is None else default_calibration(*self.sensor_range)
        sim = SimulatedSensor(self._dev_bus, wrench=emu.wrench, calibration=calibration)
        sim.serve_on(asyncio.get_running_loop())
        emu_task: asyncio.Task | None = None
        runner: ServerRunner | None = None
        try:
            try:
                await self.sensor.start()
                await self.sensor.tare(tare_samples)
            except PollingStopped as exc:  # an error in the driver's polling, not the host
                raise LoopbackFault(f"the force sensor's driver failed at the start ({exc})") from None
            except (TimeoutError, OSError) as exc:  # a starved host can keep the simulated sensor from answering
                raise LoopbackFault(f"the simulated force sensor did not answer at the start ({exc}): the host "
                                    "held this process off for too long; run it again") from None
            server = RsiServer(self.eth, task, "127.0.0.1", self.limits, period=self.period)
            runner = ServerRunner(server, "127.0.0.1", 0, listeners(server, emu), status_log=False)
            port = await runner.start()
            emu_task = asyncio.create_task(emu.run(("127.0.0.1", port)))
            if on_started is not None:
                on_started(server, emu)
            server_summary = await runner.run(stop_when=lambda: stop_when() or emu_task.done(), stop_grace_s=0.1,
                                              handle_signals=handle_signals)
            emu.stop_requested = True
            emu_summary = await emu_task
        finally:
            if emu_task is not None and not emu_task.done():
                emu_task.cancel()
            if runner is not None:
                runner.close()
            await self.sensor.stop()
            sim.stop()
            self._bus.shutdown()
            self._dev_bus.shutdown()
        return LabRun(server, server_summary, emu_summary, self.sensor.summary())


class LoopbackFault(RuntimeError):
    """The loopback could not run a trial (said in one line by the CLI); :attr:`summary` is what
    the run's parts reported (the CLI's JSON)."""

    summary: dict | None = None


def cut_short(finished: bool, emulator_summary: dict) -> str | None:
    """The fault of a run whose emulated controller stopped before the campaign ended (an
    ``RSITimeout`` after a starved host's late replies, a ``Stop`` it acted on): None if the
    campaign finished."""
    if finished:
        return None
    return f"the emulated KR C4 stopped before the campaign ended: {emulator_summary.get('stop')}"


__all__ = ["EmulatedLab", "LabRun", "LoopbackFault", "SIMULATED_REPLY_TIMEOUT_S", "cut_short"]
