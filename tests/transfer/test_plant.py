"""rthshil.plant: the one simulated chain of the virtual experiment and the emulator's cell."""

import threading

import pytest

from rthshil.model.specimen import Specimen
from rthshil.transfer.plant import CartesianMotion, ForceHistory, Plant, VerticalMotion


def test_an_ideal_plant_shows_a_command_pre_plus_post_later(table1):
    z0 = table1.z0
    plant = Plant(VerticalMotion("ideal", 0.001, z0), 0.010, 0.006, 0.001, Specimen(table1))
    assert plant.measured(0.0) == (z0,) and plant.force == pytest.approx(table1.static_interface_force_n)
    plant.command(0.0, (z0 - 1e-3,))
    for _ in range(30):
        plant.step()
    assert plant.t == pytest.approx(0.030)
    # the actuator steps at 10 ms; 6 ms later it shows, linear between the 1 ms samples
    assert plant.measured(0.015)[0] == z0
    assert plant.measured(0.0155)[0] == pytest.approx(z0 - 0.5e-3)
    assert plant.measured(0.016)[0] == pytest.approx(z0 - 1e-3)


def test_the_cartesian_robot_carries_the_specimen_on_its_z_axis(table1):
    robot = CartesianMotion("ideal", 0.001, table1.z0)
    plant = Plant(robot, 0.004, 0.004, 0.001, Specimen(table1))
    plant.command(0.0, (0.002, 0.0, -0.020, 0.0, 0.0, 0.0))  # 20 mm down: the lower mass lands on the ground
    for _ in range(400):
        f = plant.step()
    assert plant.measured(plant.t) == pytest.approx((0.002, 0.0, -0.020, 0.0, 0.0, 0.0))
    assert robot.interface_height_m == pytest.approx(table1.z0 - 0.020) and f < -5.0


def test_the_force_history_is_bounded_and_reads_recent_instants_from_another_thread():
    h = ForceHistory(0.001, capacity=1000, margin=10)
    h.reset(0.0)
    for k in range(1, 5000):
        h.append(float(k))
    assert len(h) == 1000  # bounded: 5000 steps kept in 1000 slots
    assert h.at(4.5) == pytest.approx(4500.0) and h.at(4.5005) == pytest.approx(4500.5)
    assert h.at(100.0) == 4999.0  # beyond the newest: held
    assert h.at(0.5) == 4010.0  # older than kept: the oldest readable value (5000 - 1000 + margin 10)
    errors = []

    def read():
        # half-way between two steps of a ramp: a read in the window is exactly half-way (k + 0.5);
        # one older than kept, or lapped while this thread waited, is the oldest kept (a whole
        # number). A slot written over while it was read gives neither.
        for _ in range(20000):
            t = (h.appended - 50.5) * 0.001
            v = h.at(t)
            if abs(v - t * 1000) > 1e-6 and abs(v - round(v)) > 1e-6:
                errors.append((t, v))

    reader = threading.Thread(target=read)
    reader.start()
    for k in range(5000, 60000):
        h.append(float(k))
    reader.join()
    assert not errors
