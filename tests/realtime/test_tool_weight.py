"""A tool that turns with the flange must not read its own weight as a specimen force: the KR C4
emulator turns the KR16's flange (RKorr B) with a 2 kg tool on its simulated CAN sensor, and the
force channel with the tool (``[sensor.force.tool]``) reads the specimen's force alone, the one
without it the tool's weight."""

import asyncio
import itertools

import can
import numpy as np
import pytest

from ftsensor import FTSensor, SimulatedSensor
from rsi_emulator.emulator import Emulator, EmulatorSettings
from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.model.toolframe import ToolFrame
from rthshil.protocol.ethernet import default_config_path, load_ethernet_config
from rthshil.rsi.forces import SensorTurn
from rthshil.rsi.runner import ServerRunner
from rthshil.rsi.server import RsiServer
from rthshil.rsi.settings import ForceChannel
from rthshil.rsi.tasks import TrialFreeTask

ETH = load_ethernet_config(default_config_path("cartesian"))
TOOL = ToolFrame(tool_mass_kg=2.0, tool_com_m=(0.0, 0.0, 0.1))
_n = itertools.count()


class TurnAndRead(TrialFreeTask):
    """Turn the flange by 4.5 deg about B over 1 s and hold; read Fx through both channels."""

    name = "turn-and-read"

    def __init__(self, sensor, channels):
        self.sensor, self.channels = sensor, channels
        self.turns = [SensorTurn(c) for c in channels]
        self.finished, self.fault = False, None
        self.readings: list[tuple[float, ...]] = []

    def on_cycle(self, msg, t_robot, cycles, t_arrival, late=0):
        pose = msg.pose("RIst")
        for turn in self.turns:
            turn.update(pose)
        s = self.sensor.valid_sample_at(t_arrival)
        if s is not None:
            self.readings.append(tuple(c.force(s.wrench, t.now) for c, t in zip(self.channels, self.turns)))
        self.finished = t_robot >= 2.0
        return (0.0, 0.0, 0.0, 0.0, 4.5 * min(1.0, t_robot), 0.0)

    def summary(self):
        return {"task": self.name}


def test_the_tool_channel_removes_the_tools_weight_as_the_flange_turns():
    sc = apply_overrides(load_scenario("kist-table1"), {"specimen.model": "spring", "specimen.mass_kg": 0.0})

    async def main():
        channel = f"tool-weight-{next(_n)}"
        emu = Emulator(ETH, EmulatorSettings(server=("127.0.0.1", 0), actuator="kr16", pre_delay_s=0.008,
                                             post_delay_s=0.008, tool=TOOL), sc, status_stream=None)
        dev, bus = can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual", channel=channel)
        sim = SimulatedSensor(dev, wrench=emu.wrench, noise_counts=0.0)
        sim.start()
        sensor = FTSensor(bus, reply_timeout_s=0.005)
        try:
            await sensor.start()
            await sensor.tare(50)  # at the start pose, as a lab tares
            plain, with_tool = ForceChannel(component=0), ForceChannel(component=0, tool=TOOL)
            task = TurnAndRead(sensor, (plain, with_tool))
            server = RsiServer(ETH, task, "127.0.0.1")
            runner = ServerRunner(server, "127.0.0.1", 0, status_log=False)
            port = await runner.start()
            job = asyncio.ensure_future(emu.run(("127.0.0.1", port)))
            summary = await runner.run(stop_grace_s=0.1)
            emu.stop_requested = True
            await asyncio.wait_for(job, 10)
            runner.close()
        finally:
            await sensor.stop()
            sim.stop()
            dev.shutdown()
            bus.shutdown()
        return summary, task

    summary, task = asyncio.run(main())
    # the turn as commanded: the ramp (0.018 deg a cycle) runs two cycles ahead of the correction
    # the robot reports in force; one late reply makes that three, beyond the server's 0.05 deg a
    # cycle, and that one cycle is clipped (as it must be). Without a late packet nothing is.
    assert summary["clipped"] == 0 or summary["robot_late_packets"] > 0
    plain, with_tool = np.array(task.readings[-50:]).T  # the last 0.2 s, turned and held
    weight_x = 2.0 * 9.81 * np.sin(np.radians(4.5))  # 1.54 N of the tool's weight along the sensor's x
    assert abs(plain.mean()) == pytest.approx(weight_x, rel=0.05)
    assert abs(with_tool.mean()) < 0.05  # the specimen's (none): the weight removed
