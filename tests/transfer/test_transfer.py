import math

import pytest

from rthshil.model.specimen import Specimen
from rthshil.transfer.actuators import IdealActuator, SecondOrderActuator
from rthshil.transfer.delays import TransportDelay
from rthshil.transfer.registry import make_actuator


def test_transport_delay_returns_the_input_tau_ago_interpolated():
    d = TransportDelay(0.010)
    d.reset(5.0)
    for k in range(100):
        d.push(k * 0.004, math.sin(k * 0.004 * 3.0))
    assert d.value(0.005) == 5.0  # before the first sample: the initial value
    # at t = 0.206 the input at 0.196 lies between samples 49 (0.196) and 50 (0.200)
    assert d.value(0.206) == pytest.approx(math.sin(0.196 * 3.0), abs=1e-12)
    t_s = 0.2111 - 0.010
    lo = math.floor(t_s / 0.004)
    a, b = math.sin(lo * 0.004 * 3), math.sin((lo + 1) * 0.004 * 3)
    assert d.value(0.2111) == pytest.approx(a + (b - a) * (t_s - lo * 0.004) / 0.004, abs=1e-12)
    # beyond the newest sample: hold it
    assert d.value(10.0) == pytest.approx(math.sin(99 * 0.004 * 3.0))


def test_transport_delay_rejects_negative_delay():
    with pytest.raises(ValueError):
        TransportDelay(-0.001)


def test_ideal_actuator_is_exact():
    a = IdealActuator()
    a.reset(0.1)
    a.step(0.001, 0.1002)
    assert a.position == 0.1002 and a.velocity == pytest.approx(0.2)


def test_second_order_actuator_has_unit_dc_gain_and_its_lag():
    dt = 0.001
    act = SecondOrderActuator(20.0, 0.7, dt=dt)
    act.reset(0.0)
    for _ in range(2000):
        act.step(dt, 0.01)
    assert act.position == pytest.approx(0.01, abs=1e-9)
    # A slow ramp is followed with lag 2 zeta / wn
    act.reset(0.0)
    for k in range(1, 3001):
        act.step(dt, 0.01 * k * dt)
    lag = (0.01 * 3.0 - act.position) / 0.01
    assert lag == pytest.approx(2 * 0.7 / (2 * math.pi * 20.0), rel=1e-3)
    with pytest.raises(ValueError):
        make_actuator("hydraulic", dt)


def test_specimen_rests_in_equilibrium_and_lands_on_the_ground(table1):
    sp = Specimen(table1)
    z = sp.zp
    for _ in range(200):
        f = sp.step(0.001, z, 0.0)
    assert f == pytest.approx(table1.static_interface_force_n, abs=1e-9)
    assert sp.y == pytest.approx(0.013, abs=1e-12)
    # Lower the interface by 20 mm: the mass rests on the ground, the spring pushes up.
    for k in range(1, 1001):
        sp.step(0.001, z - 0.02 * min(1.0, k / 500), 0.0)
    assert sp.in_contact and sp.force < -10.0 and sp.ground_force() > 10.0
