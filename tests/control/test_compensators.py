"""Delay compensators against hand-computed cases: a pure delay, a first-order lag, polynomials."""


import numpy as np
import pytest

from rthshil.base.config import ConfigError
from rthshil.control.compensators import (
    AdaptiveTimeSeries,
    PolynomialExtrapolation,
    lagrange_extrapolation,
    make_compensator,
)
from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.model.settings import CompensatorSettings

T = 0.004


def test_the_third_order_weights_are_horiuchis():
    lam = 1.7
    want = [(1 + lam) * (2 + lam) * (3 + lam) / 6, -lam * (2 + lam) * (3 + lam) / 2,
            lam * (1 + lam) * (3 + lam) / 2, -lam * (1 + lam) * (2 + lam) / 6]
    np.testing.assert_allclose(lagrange_extrapolation(3, lam), want, rtol=1e-14)
    assert sum(lagrange_extrapolation(2, 0.3)) == pytest.approx(1.0)


@pytest.mark.parametrize("delay_ms", [4.0, 6.0, 30.0, 60.0])
def test_extrapolation_predicts_a_cubic_exactly_the_delay_ahead(delay_ms):
    comp = PolynomialExtrapolation(delay_ms * 1e-3, T, order=3)
    x = lambda t: 0.01 * t - 0.2 * t ** 2 + 0.5 * t ** 3  # noqa: E731
    out = [comp.command(x(k * T), 0.0, 0.0) for k in range(60)]
    assert out[0] == x(0.0)  # no history yet: the target itself
    assert out[-1] == pytest.approx(x(59 * T + delay_ms * 1e-3), rel=1e-9)
    assert comp.spacing == max(1, int(np.ceil(delay_ms / 4.0 / 2.0)))
    assert PolynomialExtrapolation(0.02, T).order == 1  # the default (README: the higher orders in the loop)


def _closed_loop(comp, plant, n=3000):
    """Drive ``plant(u) -> x_m`` with the compensator's command for a two-tone target (0.3 and
    1 Hz: with one tone x and x'' are proportional and a0, a2 not separable); returns the
    targets and measurements (relative to the start)."""
    t = np.arange(n) * T
    xt = 0.01 * np.sin(2 * np.pi * 1.0 * t) + 0.01 * np.sin(2 * np.pi * 0.3 * t)
    xm = np.zeros(n)
    u = 0.0
    for k in range(n):
        xm[k] = plant(u)
        u = comp.command(xt[k], xm[k], u)
    return xt, xm


def test_ats_identifies_a_pure_delay_and_removes_it():
    d = 10  # cycles: 40 ms
    comp = AdaptiveTimeSeries(CompensatorSettings(kind="ats", delay_s=0.0, window_s=0.4), T)
    line = [0.0] * d

    def delay(u):
        line.append(u)
        return line.pop(0)

    xt, xm = _closed_loop(comp, delay)
    # x_m(t) = u(t - 40 ms) (plus the cycle the command takes to leave): a1 -> the delay, a0 -> 1
    assert comp.a[0] == pytest.approx(1.0, abs=0.05)
    assert comp.a[1] == pytest.approx((d + 1) * T, rel=0.1)
    err_late = np.sqrt(np.mean((xt[-500:] - xm[-500:]) ** 2))
    uncompensated = np.sqrt(np.mean((xt[-500:] - np.roll(xt, d + 1)[-500:]) ** 2))
    assert err_late < uncompensated / 5


def test_ats_identifies_a_first_order_lag():
    tc = 0.03
    comp = AdaptiveTimeSeries(CompensatorSettings(kind="ats", delay_s=0.0), T)
    state = [0.0]
    a = np.exp(-T / tc)

    def lag(u):
        state[0] = a * state[0] + (1 - a) * u
        return state[0]

    _closed_loop(comp, lag)
    # x_m' = (u - x_m) / tc, so u = x_m + tc x_m': a0 = 1, a1 = tc (plus half a cycle of hold)
    assert comp.a[0] == pytest.approx(1.0, abs=0.05)
    assert comp.a[1] == pytest.approx(tc + T, rel=0.15)


def test_ats_does_not_learn_from_a_robot_at_rest():
    comp = AdaptiveTimeSeries(CompensatorSettings(kind="ats", delay_s=0.02), T)
    for _ in range(500):
        comp.command(0.0, 1e-7 * np.random.default_rng(0).standard_normal(), 0.0)
    assert comp.updates == 0 and comp.skipped > 0 and list(comp.a) == [1.0, 0.02, 0.0]


def test_ats_ignores_a_non_finite_measurement():
    comp = make_compensator(CompensatorSettings(kind="ats", delay_s=0.02), T)
    for k in range(300):
        comp.command(0.001 * k, float("nan") if k % 7 == 0 else 0.001 * k, 0.001 * k)
    assert np.all(np.isfinite(comp.a))


@pytest.mark.parametrize("key, value", [("compensator.kind", "smith"), ("compensator.delay_s", -0.01),
                                        ("compensator.order", 9), ("compensator.a0_range", [2.0, 3.0]),
                                        ("compensator.window_s", 0.0)])
def test_bad_compensator_settings_are_refused(key, value):
    with pytest.raises(ConfigError, match="compensator"):
        apply_overrides(load_scenario("kist-table1"), {key: value})


