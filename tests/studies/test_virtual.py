"""Acceptance of the virtual experiment: Fig. 5 convergence, divergence, and the NPC's role."""

import numpy as np
import pytest

from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.settings import TransferSettings

from ..conftest import DATA


def _campaign(scenario, delay_ms, trials, actuator="second-order"):
    t = TransferSettings(delay_ms * 1e-3, delay_ms * 1e-3, actuator)
    return VirtualExperiment(scenario, t).run(trials)


def _e(result):
    return np.array([t.e_rms_rel for t in result.trials])


def test_tau_10ms_converges_tenfold_and_the_npc_barely_intervenes(table1):
    res = _campaign(table1, 10, 20)
    e = _e(res)
    assert len(e) == 20 and e[0] / e.min() >= 10.0
    assert 1e-4 < res.trials[0].e_max_m < 1e-3  # trial-1 tracking errors of a few 1e-4 m
    assert max(t.npc_max_force_n for t in res.trials) < 0.1 * 28.7
    assert max(t.npc_energy_j for t in res.trials) < 0.01


def test_tau_60ms_diverges_with_4hz_and_converges_with_2hz(table1):
    e4 = _e(_campaign(table1, 60, 20))
    assert e4[-1] > 3.0 * e4[0] and e4[-1] > e4[-5]
    e2 = _e(_campaign(apply_overrides(table1, {"ilc.q_cut_hz": 2.0}), 60, 20))
    assert e2[0] / e2[-1] >= 5.0


def test_without_npc_the_loop_goes_unstable_in_contact_and_with_npc_it_stays_bounded():
    t2 = load_scenario("kist-table2")  # d_num = 100 N s/m; 2 x 16 ms as over RSI
    with_npc = _campaign(t2, 16, 1).trials[0]
    without = _campaign(apply_overrides(t2, {"npc.enabled": False}), 16, 1).trials[0]
    assert without.npc_max_force_n == 0.0
    assert without.e_max_m > 10.0 * with_npc.e_max_m
    assert with_npc.e_max_m < 1e-3


def test_the_1dof_matrix_model_runs_exactly_like_the_builtin(table1):
    a = _campaign(table1, 10, 2)
    b = _campaign(load_scenario(DATA / "one_dof_matrices.toml"), 10, 2)
    assert _e(a) == pytest.approx(_e(b), rel=1e-6)


def test_a_users_two_dof_model_runs_and_learns():
    sc = load_scenario(DATA / "two_dof.toml")
    e = _e(_campaign(sc, 10, 6))
    assert np.all(np.isfinite(e)) and e[-1] < 0.5 * e[0]


def test_the_ideal_actuator_leaves_only_the_delays(table1):
    e = _e(_campaign(table1, 10, 5, actuator="ideal"))
    assert e[-1] < e[0] / 4.0
