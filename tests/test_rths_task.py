"""The rths task through the real server and force-sensor driver, against a test-side robot."""

import asyncio
import re
import socket
import threading
import time

import can
import numpy as np

from ftsensor import FTSensor, SimulatedSensor
from rthshil.cli import apply_overrides
from rthshil.rsi.ethernet import load_ethernet_config
from rthshil.rsi.recorder import Recorder
from rthshil.rsi.server import RsiServer
from rthshil.rsi.tasks import ForceChannel, RthsTask
from rthshil.specimen import Specimen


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


async def test_rths_task_runs_trials_over_udp_with_the_can_sensor(table1, tmp_path):
    sc = apply_overrides(table1, {"excitation.frequency_hz": 1.0})  # 1 s trials keep the test short
    wrench = [0.0, 0.0, sc.static_interface_force_n, 0.0, 0.0, 0.0]
    bus, dev = can.Bus(interface="virtual", channel="rths"), can.Bus(interface="virtual", channel="rths")
    sim = SimulatedSensor(dev, wrench=lambda: tuple(wrench), noise_counts=0.5, offset_counts=[0] * 6)
    sim.start()
    sensor = FTSensor(bus)
    await sensor.start()
    task = RthsTask(sc, sensor, trials=2, settle_s=0.2, return_s=0.3, force=ForceChannel(component=2))
    rec_path = tmp_path / "run.csv"
    server = RsiServer(load_ethernet_config(), task, "127.0.0.1", recorder=Recorder(rec_path))
    loop = asyncio.get_running_loop()
    transport, _ = await loop.create_datagram_endpoint(lambda: server, local_addr=("127.0.0.1", 0))
    port = transport.get_extra_info("sockname")[1]
    stop = threading.Event()
    robot = asyncio.create_task(asyncio.to_thread(_robot, port, sc, wrench, stop))
    try:
        for _ in range(100):
            await asyncio.sleep(0.1)
            if task.finished or task.fault:
                break
    finally:
        stop.set()
        await robot
        transport.close()
        server.recorder.close()
        server.thaw()
        await sensor.stop()
        sim.stop()
        bus.shutdown()
        dev.shutdown()
    assert task.fault is None and task.finished
    assert [r.completed for r in task.results] == [True, True]
    e = [r.e_rms_rel for r in task.results]
    assert np.all(np.isfinite(e)) and e[1] < e[0]  # learning acts between the trials
    # the specimen touched the ground: the measured force went negative
    assert min(task.records[0].force_meas) < -5.0
    data = np.loadtxt(rec_path, delimiter=",", skiprows=1)
    assert len(data) > 400 and np.isfinite(data[:, 2]).sum() > 400


def test_force_age_rule_holds_the_last_force_and_faults_when_it_is_too_old(table1):
    from types import SimpleNamespace

    from rthshil.rsi.codec import RobMessage

    class Sensor:
        def __init__(self):
            self.samples = []

        def valid_sample_at(self, t):
            ok = [s for s in self.samples if s.t <= t]
            return ok[-1] if ok else None

    sensor = Sensor()
    sc = table1
    task = RthsTask(sc, sensor, trials=1, settle_s=0.0, return_s=0.0, force=ForceChannel(fault_after_s=0.05))
    f0 = sc.static_interface_force_n
    sensor.samples.append(SimpleNamespace(t=0.0, wrench=(0, 0, f0, 0, 0, 0)))
    msg = RobMessage(1, "KUKA", {"RIst": (0, 0, 900.0, 0, 0, 0)})
    task.on_cycle(msg, 0.0, 1, 0.0)  # settle -> trial
    task.on_cycle(msg, 0.004, 1, 0.004)  # cycle 0
    task.on_cycle(msg, 0.008, 1, 0.008)  # forces 4..7 ms old: stale, held, no fault
    assert task.fault is None and task._invalid >= 1
    task.on_cycle(msg, 0.1, 1, 0.1)  # the newest valid force is ~100 ms old
    assert "no valid force" in task.fault
