"""Delay-aware ILC: the measurement-side delay from the data, the re-aligned error, contact onset."""

import numpy as np
import pytest

from rthshil.base.config import ConfigError
from rthshil.control.alignment import aligned_error, contact_onset, estimate_measurement_delay
from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.studies.virtual import run_campaign
from rthshil.transfer.settings import TransferSettings


def _contact_trial(lag_s: float, noise: float = 0.0):
    """A robot moving down into contact and back; the force is that of a spring on a lower mass
    held by the ground (affine in the robot's position) while in contact; z'meas is the robot's
    position ``lag_s`` late, sampled every 4 ms."""
    dt, period = 0.001, 0.004
    t_step = np.arange(4000) * dt
    robot = lambda t: 0.12 - 0.01 * (1 - np.cos(2 * np.pi * 0.25 * t))  # noqa: E731
    contact_height = 0.105
    z = robot(t_step)
    force = np.where(z < contact_height, 3.7 + 8650.0 * (z - contact_height), 3.7)
    force = force + noise * np.random.default_rng(0).standard_normal(force.size)
    t_cycle = np.arange(1001) * period
    z_meas = robot(t_cycle - lag_s)
    return t_step, force, t_cycle, z_meas


@pytest.mark.parametrize("lag_ms", [0.0, 10.0, 16.0, 37.0])
def test_the_estimate_recovers_a_known_measurement_delay(lag_ms):
    t_step, force, t_cycle, z_meas = _contact_trial(lag_ms * 1e-3, noise=0.05)
    assert estimate_measurement_delay(t_step, force, t_cycle, z_meas, 3.7) == pytest.approx(lag_ms * 1e-3, abs=1e-3)


def test_without_contact_there_is_no_estimate():
    t_step = np.arange(4000) * 0.001
    t_cycle = np.arange(1001) * 0.004
    assert estimate_measurement_delay(t_step, np.full(4000, 3.7), t_cycle, np.zeros(1001), 3.7) is None


def test_a_pure_delay_re_aligned_leaves_no_error():
    t = np.arange(1001) * 0.004
    z = np.sin(2 * np.pi * 0.25 * t)
    z_meas = np.sin(2 * np.pi * 0.25 * (t - 0.012))  # exactly 3 cycles late
    e = aligned_error(t, z, z_meas, 0.012)
    assert np.max(np.abs(e[:-3])) < 1e-12  # the last 3 cycles have no later measurement: held
    assert np.max(np.abs(z - z_meas)) > 0.018  # while e_track is not small (2 pi f tau = 0.019)


def test_contact_onset_ignores_ringing_and_finds_a_held_departure():
    t = np.arange(3000) * 0.001
    f = 1.0 + 0.5 * np.sin(2 * np.pi * 47 * t) * (t < 0.2)  # free-flight ringing, +- 50 % of the static force
    f[t >= 1.5] = 1.0 - 0.01 * (t[t >= 1.5] - 1.5) / 0.001  # contact: falls 10 mN per ms from 1.5 s
    onset = contact_onset(t, f, 1.0)
    assert onset == pytest.approx(1.5 + 0.026, abs=1.5e-3)  # 0.25 N below, a quarter of the static force
    assert contact_onset(t, np.ones(3000), 1.0) is None


def test_the_alignment_setting_is_checked():
    sc = load_scenario("kist-table1")
    with pytest.raises(ConfigError, match="ilc.align"):
        apply_overrides(sc, {"ilc.align": "auto"})
    with pytest.raises(ConfigError, match="measurement_delay_s"):
        apply_overrides(sc, {"ilc.measurement_delay_s": -0.01})


def _onset_errors(align: str, trials: int = 10):
    sc = apply_overrides(load_scenario("kist-table1"), {"ilc.align": align})
    d = run_campaign(sc, TransferSettings.of(sc), trials).as_dict()
    return d, [t["contact_onset_error_ms"] for t in d["trials"]]


def test_delay_aware_ilc_fixes_the_early_contact_of_fig_4b():
    plain, plain_onsets = _onset_errors("none")
    aware, aware_onsets = _onset_errors("estimate")
    # plain ILC makes the robot lead by the measurement-side delay: contact comes early
    assert plain_onsets[-1] < -4.0
    # learning on the re-aligned error puts the contact within one RSI cycle of the reference
    assert abs(aware_onsets[-1]) < 4.0
    est = aware["trials"][-1]["measurement_delay_ms"]
    assert 9.0 <= est <= 12.0  # 10 ms post-processing delay (the specimen's damper leads by d/k = 1.2 ms)
    # and it learns no worse: the error it learns on ends no higher than plain ILC's, falling
    # as many times over from its (smaller) trial-1 value, within a fifth
    plain_e = [t["e_rms_rel"] for t in plain["trials"]]
    aware_e = [t["e_rms_rel_aligned"] for t in aware["trials"]]
    assert aware_e[-1] <= plain_e[-1]
    assert aware_e[0] / aware_e[-1] >= 0.8 * plain_e[0] / plain_e[-1]


def test_a_fixed_measurement_delay_is_used_as_given():
    sc = apply_overrides(load_scenario("kist-table1"), {"ilc.align": "fixed", "ilc.measurement_delay_s": 0.008})
    d = run_campaign(sc, TransferSettings.of(sc), 2, with_reference=False).as_dict()
    assert [t["measurement_delay_ms"] for t in d["trials"]] == [8.0, 8.0]
