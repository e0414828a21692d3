"""The multi-axis experiment over RSI: kist-table1-3d through the server, the emulated KR16 moving
its flange in x, y and z, the simulated six-axis sensor on CAN; against the virtual run of the
same core and robot model."""

from __future__ import annotations

import asyncio
from dataclasses import replace

import numpy as np
import pytest

from rthshil.control.multirecord import server_columns
from rthshil.lab.loopback import loopback_transfer
from rthshil.lab.multiloopback import run_multi_axis_loopback
from rthshil.model.multiscenario import load_multi_axis_scenario
from rthshil.model.period import DEFAULT_PERIOD
from rthshil.rsi.settings import TrialHealth
from rthshil.studies.multivirtual import run_multi_axis_campaign

from ..helpers.roomy import ROOMY_HEALTH, roomy_force

ROOMY = {"health": ROOMY_HEALTH, "force": roomy_force(), "timeout": 2500}  # a loaded host: room, not a fault
# a trial held against virtual's on an earthquake record: one the host starved of its cycles (the
# loopback's own rule on late cycles) is run again, not compared. Beside two CPU hogs, runs with
# 168 to 332 late packets were 5 % to 210 % off virtual's, runs with at most 118 within 0.7 % even
# with 78 % of their steps' force samples stale (the staleness rule stays roomy)
FAITHFUL = {"health": TrialHealth(max_stale_force_share=1.0), "force": roomy_force(), "timeout": 2500}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    sc = load_multi_axis_scenario("kist-table1-3d")
    transfer = loopback_transfer(sc, "kr16", None, None, DEFAULT_PERIOD)
    record = tmp_path_factory.mktemp("multiaxis") / "record.csv"
    loop = asyncio.run(run_multi_axis_loopback(sc, transfer, 3, DEFAULT_PERIOD, str(record), **ROOMY))
    virtual = run_multi_axis_campaign(sc, transfer, 1, with_reference=False)
    return loop, virtual, record


def test_loopback_trial_one_equals_virtual(runs):
    loop, virtual, _ = runs
    first = [t for t in loop.campaign.trials if not t.repeated][0]
    for axis in ("x", "y", "z"):
        assert first.e_rms_rel_axes[axis] == pytest.approx(virtual.trials[0].e_rms_rel_axes[axis], rel=0.01)
    # its steps were integrated before their datagrams (the server's work ahead), the cycles
    # taking them whole or in part: how many is the host's timing, that some were is the design
    ahead = loop.server["task"]["steps_ahead"]
    assert ahead["taken"] + ahead["partly"] > 0, ahead


def test_every_axis_learns_and_the_others_stay_still(runs):
    loop, _, _ = runs
    trials = [t for t in loop.campaign.trials if not t.repeated]
    assert loop.campaign.fault is None, loop.campaign.fault
    assert len(trials) == 3 and all(t.stable for t in trials), [(t.trial, t.stable, t.reason) for t in trials]
    for axis in ("x", "y", "z"):  # ILC halves each trial's error here; a starved host's trial learns less
        errors = [t.e_rms_rel_axes[axis] for t in trials]
        assert errors[2] < 0.8 * errors[0], (axis, errors)
    still = loop.as_dict()["uncommanded_axes"]
    assert set(still) == {"a_deg", "b_deg", "c_deg"} and max(still.values()) < 0.01, still


def test_the_record_has_every_axis(runs):
    _, _, record = runs
    with open(record) as fh:
        header = fh.readline().strip().split(",")
        rows = np.loadtxt(fh, delimiter=",")
    assert header == server_columns(("x", "y", "z"))
    trial = rows[rows[:, header.index("phase")] == 1]
    for axis in ("x", "y", "z"):
        assert np.all(np.isfinite(trial[:, header.index(f"{axis}_meas_m")]))
    # the lateral axes really moved: the base's 10 mm and 6 mm raised cosines
    assert np.ptp(trial[:, header.index("x_meas_m")]) > 5e-3 and np.ptp(trial[:, header.index("y_meas_m")]) > 3e-3


def test_marths_over_rsi_turns_the_flange_as_virtual_does():
    """The frame's joint in x and b: RKorr X and B to the KR16, the moment from the six-axis sensor
    (rated for the specimen), the turn read back from RIst's orientation."""
    from rthshil.model.overrides import apply_overrides

    sc = apply_overrides(load_multi_axis_scenario("marths-elcentro"),
                         {"excitation.duration_s": 7.0, "ilc.enabled": False})
    transfer = loopback_transfer(sc, "kr16", None, None, DEFAULT_PERIOD)
    loop = asyncio.run(run_multi_axis_loopback(sc, transfer, 1, DEFAULT_PERIOD, **FAITHFUL))
    virtual = run_multi_axis_campaign(sc, transfer, 1, with_reference=False)
    assert loop.campaign.fault is None, loop.campaign.fault
    (first,) = [t for t in loop.campaign.trials if not t.repeated]
    assert first.stable
    for axis in ("x", "b"):
        assert first.e_rms_rel_axes[axis] == pytest.approx(virtual.trials[0].e_rms_rel_axes[axis], rel=0.03)
    still = loop.as_dict()["uncommanded_axes"]
    assert set(still) == {"y_mm", "z_mm", "a_deg", "c_deg"}
    assert max(still["y_mm"], still["z_mm"]) < 0.05 and max(still["a_deg"], still["c_deg"]) < 0.01


def test_serve_runs_a_multi_axis_scenario_against_the_emulator(tmp_path):
    """``serve --task rths`` as a real cell runs it: the sensor driver on CAN, the emulated KR C4 over
    UDP, the record with every axis; a link that cannot carry the axes is refused before anything."""
    import itertools
    import socket

    import can

    from ftsensor import SimulatedSensor
    from rsi_emulator.emulator import Emulator, EmulatorSettings
    from rthshil.base.config import ConfigError
    from rthshil.model.overrides import apply_overrides
    from rthshil.protocol.ethernet import default_config_path, load_ethernet_config
    from rthshil.rsi.serve import ServeRun, check, serve
    from rthshil.rsi.settings import ServeConfig

    base = ServeConfig()
    roomy = replace(base, experiment=replace(base.experiment, health=ROOMY_HEALTH),
                    sensor=replace(base.sensor, force=roomy_force()))

    sc = apply_overrides(load_multi_axis_scenario("kist-table1-3d"), {"excitation.frequency_hz": 1.0})
    eth = load_ethernet_config(default_config_path("cartesian"))
    with pytest.raises(ConfigError, match="axis corrections"):
        check(ServeConfig(), ServeRun("rths", load_ethernet_config(default_config_path("axis")), "127.0.0.1", 0,
                                      "127.0.0.1", scenario=sc))
    with pytest.raises(ConfigError, match="limit"):
        check(ServeConfig(), ServeRun("rths", eth, "127.0.0.1", 0, "127.0.0.1",
                                      scenario=apply_overrides(sc, {"excitation.amplitude": [0.01, 0.006, 0.2]})))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    record = tmp_path / "serve.csv"
    channel = f"serve-multiaxis-{next(itertools.count())}-{port}"

    async def main():
        emu = Emulator(eth, EmulatorSettings(server=("127.0.0.1", port), actuator="kr16", pre_delay_s=0.010,
                                             post_delay_s=0.010), sc, status_stream=None)
        dev = can.Bus(interface="virtual", channel=channel)
        sim = SimulatedSensor(dev, wrench=emu.wrench)
        sim.start()
        run = ServeRun("rths", eth, "127.0.0.1", port, "127.0.0.1", scenario=sc, trials=1, record=str(record),
                       can=f"virtual:{channel}")
        check(roomy, run)
        job = asyncio.ensure_future(serve(roomy, run))
        while True:  # the server is up once its port is taken
            await asyncio.sleep(0.05)
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
                try:
                    probe.bind(("127.0.0.1", port))
                except OSError:
                    break
            assert not job.done(), job.exception()
        emu_job = asyncio.ensure_future(emu.run(("127.0.0.1", port)))
        try:
            return await asyncio.wait_for(job, 120)
        finally:
            emu.stop_requested = True
            await asyncio.wait_for(emu_job, 10)
            sim.stop()
            dev.shutdown()

    summary = asyncio.run(main())
    trials = summary["task"]["trials"]
    assert summary["task"]["axes"] == ["x", "y", "z"] and summary["fault"] is None
    assert [t for t in trials if not t["repeated"]][0]["stable"]
    with open(record) as fh:
        header = fh.readline().strip().split(",")
        rows = np.loadtxt(fh, delimiter=",")
    assert header == server_columns(("x", "y", "z"))
    trial = rows[rows[:, header.index("phase")] == 1]
    assert np.ptp(trial[:, header.index("x_meas_m")]) > 5e-3
