"""The rths task through the real server and force-sensor driver, against a test-side robot."""

import asyncio
import re
import socket
import threading
import time

import can
import numpy as np

from ftsensor import FTSensor, SimulatedSensor
from rthshil.control.record import COL, RecordWriter, read_record
from rthshil.model.overrides import apply_overrides
from rthshil.model.specimen import Specimen
from rthshil.protocol.ethernet import load_ethernet_config
from rthshil.rsi.rths import RthsTask
from rthshil.rsi.runner import ServerRunner
from rthshil.rsi.server import RsiServer

from ..helpers.roomy import ROOMY_HEALTH, roomy_force


def _robot(port, scenario, wrench, stop, z_start_mm=640.0, seconds=6.0):
    """Ideal flange: RIst.Z = start + correction (absolute mode); specimen integrated at 1 kHz."""
    spec = Specimen(scenario)
    z0 = scenario.z0
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.05)
    corr = 0.0
    ipoc = 5000
    t_next = time.perf_counter()
    zp_prev = z0
    end = time.perf_counter() + seconds
    while not stop.is_set() and time.perf_counter() < end:
        zp = z0 + corr * 1e-3
        for j in range(1, 5):  # the flange moves linearly to the new set-point over the cycle
            z = zp_prev + (zp - zp_prev) * j / 4
            spec.step(0.001, z, (zp - zp_prev) / 0.004)
            wrench[2] = spec.force
        zp_prev = zp
        ipoc += 4
        msg = (f'<Rob Type="KUKA"><RIst X="0" Y="0" Z="{z_start_mm + corr:.5f}" A="0" B="0" C="0"/>'
               f'<IPOC>{ipoc}</IPOC></Rob>')
        s.sendto(msg.encode(), ("127.0.0.1", port))
        try:
            reply = s.recv(4096).decode()
            corr = float(re.search(r' Z="([-0-9.]+)"', reply).group(1))
        except socket.timeout:
            pass
        t_next += 0.004
        time.sleep(max(0.0, t_next - time.perf_counter()))
    s.close()


async def _rths_over_udp(sc, channel, robot_seconds, stop_when, listeners=(), robot_until=None):
    """Two rths trials through the real server and sensor driver against the test-side robot;
    the robot goes away after ``robot_seconds`` or once ``robot_until(task)`` holds."""
    wrench = [0.0, 0.0, sc.static_interface_force_n, 0.0, 0.0, 0.0]
    bus, dev = can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual", channel=channel)
    sim = SimulatedSensor(dev, wrench=lambda: tuple(wrench), noise_counts=0.5, offset_counts=[0] * 6)
    sim.start()
    sensor = FTSensor(bus)
    await sensor.start()
    task = RthsTask(sc, sensor, trials=2, settle_s=0.2, return_s=0.3, force=roomy_force(), health=ROOMY_HEALTH)
    runner = ServerRunner(RsiServer(load_ethernet_config(), task, "127.0.0.1"), "127.0.0.1", 0, list(listeners),
                          status_log=False)
    port = await runner.start()
    stop = threading.Event()
    robot = asyncio.create_task(asyncio.to_thread(_robot, port, sc, wrench, stop, seconds=robot_seconds))
    try:
        def until() -> bool:
            if robot_until is not None and robot_until(task):
                stop.set()
            return stop_when(task, robot)

        summary = await runner.run(duration_s=60.0, stop_when=until)
    finally:
        stop.set()
        await robot
        runner.close()
        await sensor.stop()
        sim.stop()
        bus.shutdown()
        dev.shutdown()
    return task, summary


async def test_rths_task_runs_trials_over_udp_with_the_can_sensor(table1, tmp_path):
    sc = apply_overrides(table1, {"excitation.frequency_hz": 1.0})  # 1 s trials keep the test short
    rec_path = tmp_path / "run.csv"
    task, summary = await _rths_over_udp(sc, "rths", 60.0, lambda task, robot: task.fault is not None,
                                         [RecordWriter(rec_path)], robot_until=lambda task: task.finished)
    assert task.fault is None and task.finished and summary["ended"] == "task finished"
    assert [(r.completed, r.learned) for r in task.results] == [(True, True), (True, True)]
    e = [r.e_rms_rel for r in task.results]
    assert np.all(np.isfinite(e)) and e[1] < e[0]  # learning acts between the trials
    # the specimen touched the ground: the measured force went negative
    assert min(task.driver.first_record.force_meas) < -5.0
    data = read_record(rec_path)
    trial = data[data[:, COL["phase"]] == 1]
    cycles = task.loop.cycles
    assert len(trial) == 2 * cycles and np.all(np.isfinite(trial[:, COL["f_meas_n"]]))
    assert list(trial[:cycles, COL["k"]]) == list(range(cycles))  # every cycle of trial 1, in order
    assert summary["record_overruns"] == 0


async def test_a_robot_that_goes_away_mid_trial_is_a_fault_and_nothing_is_learned(table1):
    sc = apply_overrides(table1, {"excitation.frequency_hz": 1.0})
    def in_trial_1(task) -> bool:  # the robot dies in trial 1, however long the settle took on a loaded machine
        return task.phase == "trial" and task.loop.record.cycles_done > 50

    task, summary = await _rths_over_udp(sc, "gone", 60.0, lambda task, robot: task.fault is not None and robot.done(),
                                         robot_until=in_trial_1)
    assert "link lost in trial 1" in summary["fault"] and summary["watchdog_trips"] == 1
    assert [(r.trial, r.learned) for r in task.results] == [(1, False)] and not task.loop.ilc.delta.any()
