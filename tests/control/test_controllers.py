"""ILC (Eq. 1) against hand computations; NPC (Eq. 2) sign, passivity and guard."""

import math

import numpy as np
import pytest

from rthshil.control.ilc import IterativeLearningController
from rthshil.control.npc import PassivityController, first_order_lowpass
from rthshil.model.settings import IlcSettings, NpcGuard, NpcSettings


def test_ilc_scalar_q_matches_a_hand_computation():
    ilc = IterativeLearningController(IlcSettings(lp=0.04, q="scalar", q_scalar=0.85), 3, 0.004)
    e1 = np.array([1.0, -2.0, 0.5])
    # dILC_2 = 0.85 (0.04 e1 + 0) = [0.034, -0.068, 0.017]
    assert ilc.update(e1) == pytest.approx([0.034, -0.068, 0.017])
    e2 = np.array([0.5, 0.0, -1.0])
    # dILC_3 = 0.85 (0.04 e2 + dILC_2) = 0.85 [0.054, -0.068, -0.023]
    assert ilc.update(e2) == pytest.approx([0.0459, -0.0578, -0.01955])


def test_ilc_lowpass_q_is_zero_phase_with_half_gain_at_the_cutoff():
    fs, n = 250.0, 1000
    t = np.arange(n) / fs
    ilc = IterativeLearningController(IlcSettings(lp=1.0, q="lowpass", q_cut_hz=4.0), n, 1 / fs)
    window = np.sin(np.pi * t / t[-1]) ** 2  # no edge transients
    for f_hz, gain in ((0.5, 1.0), (4.0, 0.5), (20.0, 0.0)):
        x = window * np.sin(2 * np.pi * f_hz * t)
        y = ilc.robustness_filter(x)
        mid = slice(n // 4, 3 * n // 4)
        assert np.dot(y[mid], x[mid]) / np.dot(x[mid], x[mid]) == pytest.approx(gain, abs=0.03)
        # zero phase: the output is in phase with the input (no quadrature component)
        q = window * np.cos(2 * np.pi * f_hz * t)
        assert abs(np.dot(y[mid], q[mid])) < 0.03 * np.dot(x[mid], x[mid])


def test_ilc_rejects_unusable_input():
    ilc = IterativeLearningController(IlcSettings(), 4, 0.004)
    with pytest.raises(ValueError, match="4"):
        ilc.update(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        ilc.update(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="q_cut_hz"):
        IterativeLearningController(IlcSettings(q_cut_hz=200.0), 4, 0.004)


def test_first_order_lowpass_coefficients():
    a, b = first_order_lowpass(0.01, 0.001)
    assert a == pytest.approx(math.exp(-0.1)) and a + b == pytest.approx(1.0)


def _settled(npc, zdot, zdot_meas, f_meas, f_ad, n=200):
    for _ in range(n):
        fd = npc.step(zdot, zdot_meas, f_meas, f_ad)
    return fd


def test_npc_is_silent_while_the_transfer_system_is_passive():
    npc = PassivityController(NpcSettings(), 0.001)
    # The numerical side hands over more power than the specimen receives: passive.
    assert _settled(npc, zdot=0.01, zdot_meas=0.008, f_meas=10.0, f_ad=10.0) == 0.0


@pytest.mark.parametrize("v, meas, ratio", [
    # Moving up: the specimen receives 1.2 v F while the numerical side hands over v F.
    (0.01, 1.2, 0.2 / 2.2),
    # Moving down: the numerical side takes |v F| out, the specimen gives only 0.8 |v F|.
    (-0.01, 0.8, 0.2 / 1.8),
])
def test_npc_damps_with_the_sign_of_the_velocity_when_active(v, meas, ratio):
    npc = PassivityController(NpcSettings(), 0.001)
    fd = _settled(npc, zdot=v, zdot_meas=meas * v, f_meas=10.0, f_ad=10.0)
    assert fd == pytest.approx(800.0 * ratio * v, rel=1e-6)
    assert fd * v > 0  # -Fd on the numerical mass dissipates


def test_npc_guard_bounds_the_force_where_the_total_power_crosses_zero():
    # P_EXP = +0.1 W and P_NUM = -0.1 W: P_tot = 0 exactly, P_error = 0.2 W.
    guarded = PassivityController(NpcSettings(), 0.001)
    fd = _settled(guarded, zdot=0.01, zdot_meas=0.01, f_meas=10.0, f_ad=-10.0)
    assert 0 < fd <= 800.0 * 0.01 + 1e-12  # capped at Gd |zdot|
    assert guarded.guard_hits > 0
    raw = PassivityController(NpcSettings(guard=NpcGuard(ratio_max=1e12, power_floor_w=1e-9,
                                                         force_max_n=1e12)), 0.001)
    fd_raw = _settled(raw, zdot=0.01, zdot_meas=0.01, f_meas=10.0, f_ad=-10.0)
    assert fd_raw > 1e3 * fd  # Eq. 2 as written asks for an absurd force here


def test_npc_disabled_returns_zero():
    npc = PassivityController(NpcSettings(enabled=False), 0.001)
    assert _settled(npc, 0.01, 0.02, 10.0, 10.0) == 0.0


@pytest.mark.parametrize("t_lp, dt", [(0.01, 0.001), (0.05, 0.001), (0.002, 0.004), (1.0, 1e-5)])
def test_the_npc_filter_coefficients_are_the_zoh_discretisation(t_lp, dt):
    from scipy import signal

    from rthshil.control.npc import first_order_lowpass

    num, den, _ = signal.cont2discrete(([1.0], [t_lp, 1.0]), dt, method="zoh")
    a, b = first_order_lowpass(t_lp, dt)
    assert a == pytest.approx(float(-den[1] / den[0]), rel=1e-14)
    assert b == pytest.approx(float(num.ravel()[-1] / den[0]), rel=1e-12)


def test_a_phase_lead_learns_from_the_error_that_many_samples_later():
    ilc = IterativeLearningController(IlcSettings(lp=1.0, q="scalar", q_scalar=1.0, lead_s=0.008), 5, 0.004)
    np.testing.assert_array_equal(ilc.update(np.array([1.0, 2.0, 3.0, 4.0, 5.0])), [3.0, 4.0, 5.0, 5.0, 5.0])
    plain = IterativeLearningController(IlcSettings(lp=1.0, q="scalar", q_scalar=1.0), 5, 0.004)
    np.testing.assert_array_equal(plain.update(np.array([1.0, 2.0, 3.0, 4.0, 5.0])), [1.0, 2.0, 3.0, 4.0, 5.0])


def test_extrapolated_zdot_meas_moves_by_the_velocity_change_each_step():
    from dataclasses import replace

    from rthshil.control.hybrid import HybridLoop
    from rthshil.model.scenario import load_scenario

    sc = load_scenario("kist-table1")
    for mode, expect in (("held", [0.1, 0.1, 0.1, 0.1]), ("extrapolated", [0.1, 0.125, 0.15, 0.175])):
        loop = HybridLoop(replace(sc, npc=replace(sc.npc, zdot_meas=mode)))
        loop.start_trial()
        f = [sc.static_interface_force_n] * 4
        z0 = loop.z0
        loop.cycle(z0, ())
        loop.cycle(z0 + 0.004 * 0.1, f)  # measured velocity 0.1 m/s (0 before)
        loop.cycle(z0 + 0.004 * 0.2, f)  # steps 4..7 see it; the slope is (0.1 - 0) / 4 per step
        np.testing.assert_allclose(loop.record.zdot_meas_held[4:8], expect, rtol=1e-12)


def test_the_bank_is_one_controller_per_axis_to_the_last_bit():
    """The multi-axis loop's PassivityBank steps every axis as its own PassivityController would:
    own gain, filter, guard and observer; one axis disabled, one with a tight guard, a new T_LP."""
    from rthshil.control.npc import PassivityBank

    settings = [NpcSettings(), NpcSettings(gd_kg_per_s=300.0, t_lp_s=0.03), NpcSettings(enabled=False),
                NpcSettings(guard=NpcGuard(ratio_max=0.5, power_floor_w=0.05, force_max_n=2.0))]
    bank = PassivityBank(settings, 0.001)
    alone = [PassivityController(s, 0.001) for s in settings]
    rng = np.random.default_rng(7)
    f_ad = [10.0, -5.0, 3.0, 1.0]
    damped = [0, 0, 0, 0]
    for k in range(3000):
        if k == 1500:  # the auto tuner's new time constant on axis 1, between trials
            bank.axis(1).set_time_constant(0.005)
            alone[1].set_time_constant(0.005)
        zdot, zdot_meas, f = (rng.normal(0.0, 0.02, 4).tolist(), rng.normal(0.0, 0.02, 4).tolist(),
                              rng.normal(0.0, 20.0, 4).tolist())
        fd, fad = bank.step(zdot, zdot_meas, f, f_ad)
        expected = [c.step(v, vm, fm, fa) for c, v, vm, fm, fa in zip(alone, zdot, zdot_meas, f, f_ad)]
        assert fd == expected and fad == [a + b for a, b in zip(f, expected)]
        damped = [d + (v != 0.0) for d, v in zip(damped, fd)]
        f_ad = fad
    assert bank.guard_hits == [c.guard_hits for c in alone] and bank.guard_hits[3] > 0
    assert bank.axis(1).t_lp_s == 0.005 and bank.p_error == [c.p_error for c in alone]
    assert damped[0] > 100 and damped[1] > 100 and damped[2] == 0  # it damped; the disabled axis never
