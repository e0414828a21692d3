"""rsi-emulator --can: the simulated sensor reads the emulated cell and answers from the emulator's loop."""

import asyncio
import json
import threading

import can
import numpy as np
import pytest

from ftsensor import FTSensor, SimulatedSensor
from rsi_emulator import cli
from rthshil.model.scenario import load_scenario


async def test_the_emulator_s_sensor_answers_from_its_loop_with_the_cell_s_force(tmp_path, capsys):
    """The emulator CLI (in a thread of this process, so that python-can's virtual bus reaches it)
    on the virtual bus: a driver here reads the specimen's weight at rest through it (the cell's
    force at the start pose), and no sensor thread runs beside the emulator's."""
    out = tmp_path / "emulator.json"
    argv = ["--can", "virtual:emu-cli-sensor", "--duration", "2", "--server", "127.0.0.1:9",  # nobody answers:
            "--timeout", "10000", "--json", str(out)]  # the cell at rest
    emulator = threading.Thread(target=lambda: codes.append(cli.main(argv)), name="emulator")
    codes: list[int] = []
    bus = can.Bus(interface="virtual", channel="emu-cli-sensor")
    driver = FTSensor(bus)
    emulator.start()
    try:
        await asyncio.sleep(0.3)
        assert emulator.is_alive()
        assert [t.name for t in threading.enumerate() if t.name.startswith("sim-ft-")] == []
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
    finally:
        await driver.stop()
        await asyncio.to_thread(emulator.join, 10.0)
        bus.shutdown()
    assert codes == [0] and "served from its loop" in capsys.readouterr().err
    assert json.loads(out.read_text())["stop"] == "RSI_OFF (duration reached)"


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
