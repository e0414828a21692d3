"""rsi-emulator --can: the simulated sensor reads the emulated cell and answers from the emulator's loop."""

import argparse
import asyncio
import threading

import can
import numpy as np
import pytest

from ftsensor import FTSensor, SimulatedSensor
from rsi_emulator import cli
from rthshil.model.scenario import load_scenario


async def test_the_emulator_s_sensor_answers_from_its_loop_with_the_cell_s_force(capsys):
    """The emulator CLI on python-can's virtual bus: a driver in this process reads the specimen's
    weight at rest through it (the cell's force at the start pose), and no sensor thread runs."""
    args = cli.build_parser().parse_args(["--can", "virtual:emu-cli-sensor", "--duration", "30",
                                          "--server", "127.0.0.1:9", "--timeout", "10000"])  # nobody answers: the cell at rest
    run = asyncio.create_task(cli._run(args))
    bus = can.Bus(interface="virtual", channel="emu-cli-sensor")
    driver = FTSensor(bus)
    try:
        await asyncio.sleep(0.2)
        assert not run.done()
        assert not [t for t in threading.enumerate() if t.name.startswith("sim-ft-")]
        await driver.start()
        await asyncio.sleep(0.3)
        sample = driver.latest
        assert sample is not None and driver.summary()["replies"] > 0
        # what the same (default) sensor reads, untared, with the specimen's weight on it and with nothing
        weight = load_scenario("kist-table1").static_interface_force_n
        ref = SimulatedSensor(bus, noise_counts=0.0)
        loaded, empty = (driver.to_wrench(ref.gauges_for((0.0, 0.0, f, 0.0, 0.0, 0.0))) for f in (weight, 0.0))
        assert loaded[2] - empty[2] == pytest.approx(weight, rel=0.05)
        np.testing.assert_allclose(sample.wrench, loaded, atol=0.2)  # the noise: 2 counts per gauge
        assert "served from its loop" in capsys.readouterr().err
    finally:
        await driver.stop()
        run.cancel()
        summary = await run
        bus.shutdown()
    assert summary["stop"] == "interrupted (RSI_OFF)"


def test_a_bus_without_a_descriptor_is_served_from_a_thread():
    bus = can.Bus(interface="virtual", channel="plain-served")
    sim = SimulatedSensor(bus)
    loop = asyncio.new_event_loop()
    try:
        assert sim.serve(loop) == "thread" and sim.serving
        assert any(t.name.startswith("sim-ft-") for t in threading.enumerate())
    finally:
        sim.stop()
        loop.close()
        bus.shutdown()
    assert not sim.serving
