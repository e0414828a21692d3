"""The interface force on every axis from a six-axis wrench: the emulator's sensor reading and the
PC's channel agree as the flange turns, with the tool's weight removed; the task refuses a link
that does not carry its axes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rsi_emulator.emulator import Emulator, EmulatorSettings
from rthshil.base.config import ConfigError
from rthshil.model.multiscenario import load_multi_axis_scenario
from rthshil.model.rotations import abc_rotation, kuka_abc_deg
from rthshil.model.toolframe import ToolFrame
from rthshil.protocol.ethernet import default_config_path, load_ethernet_config
from rthshil.rsi.axesforces import AxesForceChannel
from rthshil.rsi.multirths import MultiAxisRthsTask
from rthshil.rsi.server import RsiServer
from rthshil.rsi.settings import ForceChannel


class NoSensor:
    def valid_sample_at(self, t):
        return None


def turned_emulator(tool: ToolFrame | None):
    sc = load_multi_axis_scenario("kist-table1-3d")
    emu = Emulator(load_ethernet_config(default_config_path("cartesian")),
                   EmulatorSettings(actuator="ideal", tool=tool), sc, status_stream=None)
    return sc, emu


def base_to_tool(emu) -> np.ndarray:
    """What the PC computes from RIst: the tool's orientation in the base, A B C as KUKA reports them."""
    abc = kuka_abc_deg(emu.robot.orientation())
    return abc_rotation(*(math.radians(v) for v in abc))


@pytest.mark.parametrize("tool", [None, ToolFrame(sensor_rotation=((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
                                                  sensor_offset_m=(0.0, 0.0, 0.05), tool_mass_kg=2.0,
                                                  tool_com_m=(0.01, 0.0, 0.04))])
def test_channel_reads_back_the_specimen_forces_as_the_flange_turns(tool):
    sc, emu = turned_emulator(tool)
    r_tool = tool.rotation if tool is not None else np.eye(3)
    tare_rotation = base_to_tool(emu) @ r_tool
    tare = np.array(emu.axes_wrench(np.zeros(3)))  # the sensor tared at the start: the tool's weight there
    for _ in range(50):  # turn the flange 3 deg about the base's y and 2 about z (the ideal robot: at once)
        emu.robot.step(0.001, (0.0, 0.0, 0.0, math.radians(2.0), math.radians(3.0), 0.0))
    forces = np.array([1.5, -0.7, 4.0])  # N on x, y, z, each pulling the flange toward the axis' negative
    reading = np.array(emu.axes_wrench(forces)) - tare
    channel = AxesForceChannel(sc.axes, (0.0, 0.0, 0.0), ForceChannel(tool=tool))
    now = base_to_tool(emu) @ r_tool
    np.testing.assert_allclose(channel.force(reading, (now, tare_rotation)), forces, atol=1e-9)
    if tool is not None:  # without removing the weight, 2 kg turned 3 deg reads about 1 N
        raw = AxesForceChannel(sc.axes, (0.0, 0.0, 0.0)).force(reading, (now, now))
        assert np.max(np.abs(raw - forces)) > 0.5


def test_a_link_without_the_axes_corrections_is_refused():
    sc = load_multi_axis_scenario("kist-table1-3d")
    task = MultiAxisRthsTask(sc, NoSensor(), trials=1)
    assert task.needs == ("RKorr.X", "RKorr.Y", "RKorr.Z")
    with pytest.raises(ConfigError, match="RKorr.X"):
        RsiServer(load_ethernet_config(default_config_path("axis")), task)


def test_the_datagram_s_wrenches_map_as_each_one_alone():
    """What the hot path maps in one call (the samples of a datagram, the map's rows as floats) is
    the channel's force of each wrench, with a turned tool and its weight."""
    tool = ToolFrame(sensor_rotation=((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
                     sensor_offset_m=(0.0, 0.0, 0.05), tool_mass_kg=2.0, tool_com_m=(0.01, 0.0, 0.04))
    channel = AxesForceChannel(("x", "z", "a", "c"), (0.0, 9.0, 0.0, 0.0), ForceChannel(tool=tool))
    tare = abc_rotation(0.0, math.pi, 0.0) @ tool.rotation
    now = abc_rotation(math.radians(3.0), math.radians(178.0), math.radians(-2.0)) @ tool.rotation
    rng = np.random.default_rng(5)
    wrenches = [tuple(rng.normal(0.0, 10.0, 6).tolist()) for _ in range(4)]
    for turn in ((now, tare), (tare, tare), None):
        mapped = channel.forces(wrenches, turn)
        np.testing.assert_allclose(mapped, [channel.force(w, turn) for w in wrenches], rtol=0, atol=1e-12)
    assert abs(mapped[0][1] - 9.0 + wrenches[0][2]) < 1e-12  # no turn: -Fz plus the offset


def test_steps_before_the_first_sample_hold_the_start_force():
    from types import SimpleNamespace

    from rthshil.rsi.forces import ForceSteps

    class Sensor:
        def valid_sample_at(self, t):
            return SimpleNamespace(t=0.0025, wrench=(1.0, 2.0, -3.0, 0.0, 0.0, 0.0)) if t >= 0.0025 else None

    channel = AxesForceChannel(("x", "y", "z"), (0.0, 0.0, 5.0))
    start = np.array([0.1, 0.2, 5.3])
    steps = ForceSteps(Sensor(), channel, 0.001, 4, start)
    forces, invalid = steps.samples(1, 0.004)  # steps at 0, 1, 2, 3 ms: only the last has a sample
    assert invalid == 3 and [list(f) for f in forces[:3]] == [start.tolist()] * 3
    np.testing.assert_allclose(forces[3], [-1.0, -2.0, 8.0], atol=1e-12)
    forces, invalid = steps.samples(1, 0.0075)  # the sample is 1..4 ms old: the last two stale
    assert invalid == 2
    np.testing.assert_allclose(forces, [[-1.0, -2.0, 8.0]] * 4, atol=1e-12)
