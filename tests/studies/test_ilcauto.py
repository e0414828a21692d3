"""The ILC that keeps itself convergent (--ilc auto), and rthshil compare."""

import json
import math

import numpy as np
import pytest

from rthshil.control.ilcauto import AutoTuner, criterion, estimate_delay
from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.studies.compare import markdown, run_compare, trials_to_90
from rthshil.studies.virtual import run_campaign
from rthshil.transfer.settings import TransferSettings


def test_the_delay_and_gain_of_a_delayed_scaled_signal_are_found():
    t = np.arange(1001) * 0.004
    u = 0.01 * (1 - np.cos(2 * np.pi * 0.25 * t)) + 0.002 * np.sin(2 * np.pi * 3 * t)
    y = 0.9 * np.interp(t - 0.071, t, u, left=u[0])
    tau, g = estimate_delay(t, u, y)
    assert tau == pytest.approx(0.071, abs=0.0011) and g == pytest.approx(0.9, rel=0.02)


def test_the_cut_off_satisfies_the_criterion_with_its_margin():
    # a pure delay of 131 ms (tau = 60 ms each side and the 11 ms actuator lag): by hand,
    # |1 - 0.5 e^{-i w tau}| exceeds 1 above 0.21 / tau = 1.6 Hz, so Q must be cut near 2.5 Hz
    tuner = AutoTuner(0.5, 2, 0.004)
    t = np.arange(1001) * 0.004
    u = 0.01 * (1 - np.cos(2 * np.pi * 0.25 * t)) + 0.001 * np.sin(2 * np.pi * 5 * t)
    tuner.choose(1, t, u, np.interp(t - 0.131, t, u, left=u[0]))
    assert 2.0 <= tuner.fc <= 3.0
    f = np.linspace(0.01, 125, 2000)
    assert criterion(tuner.fc, 2, 0.5, tuner.gain, tuner.delay_s, f) <= 0.9
    assert criterion(tuner.fc + 0.25, 2, 0.5, tuner.gain, tuner.delay_s, f) > 0.9  # the largest that does
    short = AutoTuner(0.5, 2, 0.004, max_cut_hz=8.0)
    short.choose(1, t, u, np.interp(t - 0.02, t, u, left=u[0]))
    assert short.fc == 8.0  # a short delay: the cap


def test_a_growing_error_rolls_back_to_the_best_correction_and_lowers_the_cut_off():
    tuner = AutoTuner(0.5, 2, 0.004)
    tuner.fc, tuner.delay_s = 4.0, 0.03
    d1, d2, d3 = np.zeros(3), np.ones(3), 2 * np.ones(3)
    assert tuner.after_trial(1, 1e-2, d1) == "learn"
    assert tuner.after_trial(2, 5e-3, d2) == "learn"
    assert tuner.after_trial(3, 7e-3, d3) == "roll-back"  # 1.4 x the best
    assert tuner.fc == 2.75 and np.array_equal(tuner.best_delta, d2)
    assert tuner.decisions[-1]["rolled_back_to_trial"] == 2 and tuner.decisions[-1]["q_cut_hz"] == 2.75
    # the best correction does worse this time: it becomes the reference, no second roll-back
    assert tuner.after_trial(4, 6e-3, d2) == "learn" and tuner.best_e == 6e-3


def _campaign(delay_ms, **over):
    sc = apply_overrides(load_scenario("kist-table1"), over) if over else load_scenario("kist-table1")
    r = run_campaign(sc, TransferSettings.of(sc, delay_s=delay_ms * 1e-3), 20, with_reference=False)
    return [t.e_rms_rel for t in r.trials], r


def test_auto_ilc_converges_at_60_ms_where_the_papers_4_hz_diverges():
    fixed, _ = _campaign(60.0)
    assert fixed[-1] > fixed[0]  # fQ,cut = 4 Hz: diverges (the paper's Fig. 5b)
    auto, r = _campaign(60.0, **{"ilc.tuning": "auto"})
    assert auto[0] / auto[-1] >= 8.0  # nobody chose fQ,cut
    decisions = r.as_dict()["ilc_decisions"]
    assert decisions[0]["reason"] == "identified" and decisions[0]["q_cut_hz"] < 4.0
    assert 120.0 <= decisions[0]["delay_ms"] <= 140.0  # 2 x 60 ms and the actuator's lag


def test_auto_ilc_does_not_diverge_at_100_ms_and_is_no_worse_at_10_ms():
    auto100, r = _campaign(100.0, **{"ilc.tuning": "auto"})
    assert auto100[-1] < auto100[0] / 4 and not r.diverged
    tuned, _ = _campaign(10.0)
    auto10, _ = _campaign(10.0, **{"ilc.tuning": "auto"})
    assert auto10[-1] <= 1.2 * tuned[-1]


def test_ats_cuts_trial_one_at_30_ms_and_ends_beside_ilc():
    plain, _ = _campaign(30.0, **{"ilc.enabled": False})
    ats, _ = _campaign(30.0, **{"ilc.enabled": False, "compensator.kind": "ats", "compensator.delay_s": 0.06})
    assert plain[0] / ats[0] >= 3.0
    ilc, _ = _campaign(30.0)
    ats_ilc, _ = _campaign(30.0, **{"compensator.kind": "ats", "compensator.delay_s": 0.06})
    assert ats_ilc[-1] <= 1.1 * ilc[-1]  # ATS makes trial 1 good, ILC learns the rest


def test_trials_to_90_percent_of_the_final_reduction():
    assert trials_to_90([1.0, 0.5, 0.2, 0.1, 0.1]) == 4  # 90 % of 0.9 is reached at 0.19 or below
    assert trials_to_90([1.0, 2.0]) is None and trials_to_90([math.nan]) is None


def test_compare_writes_one_row_per_campaign_and_resumes(tmp_path):
    res = run_compare(tmp_path, trials=2, methods=("ilc", "ats+ilc"), actuators=("second-order",),
                      delays_ms=(30.0,), workers=1)
    rows = {r["method"]: r for r in res["rows"]}
    assert set(rows) == {"ilc", "ats+ilc"}
    assert rows["ats+ilc"]["e_rms_rel_first"] < rows["ilc"]["e_rms_rel_first"]
    lines = (tmp_path / "points.jsonl").read_text().splitlines()
    again = run_compare(tmp_path, trials=2, methods=("ilc", "ats+ilc"), actuators=("second-order",),
                        delays_ms=(30.0,), workers=1)
    assert (tmp_path / "points.jsonl").read_text().splitlines() == lines and again["rows"] == res["rows"]
    assert "| ats+ilc |" in markdown(res)
    json.dumps(res)  # JSON-ready
