"""Nonlinearity from the gradients of a black-box model: the method, the frame, RTHS records."""


import json

import numpy as np
import pytest
from scipy import stats

from rthshil.analysis import baselines, frame
from rthshil.analysis.nonlinearity import MLP, Settings, holdout_mask, lagged, score
from rthshil.cli import main


def test_input_gradients_match_finite_differences():
    rng = np.random.default_rng(0)
    net = MLP(5, 7)
    w = net.init(rng) + 0.1 * rng.normal(size=sum(net.sizes))
    x = rng.normal(size=(3, 5))
    g = net.input_gradients(w, x)
    eps = 1e-6
    for j in range(5):
        dx = np.zeros(5)
        dx[j] = eps
        fd = (net.predict(w, x + dx) - net.predict(w, x - dx)) / (2 * eps)
        assert g[:, j] == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_lagged_design_and_stride():
    y = np.arange(10.0)
    x, t, names = lagged(y, 2, np.arange(10.0) * 10, stride=2)
    assert names == ["y[t-2]", "y[t-4]", "u[t-0]", "u[t-2]", "u[t-4]"]
    assert t[0] == 4.0 and list(x[0]) == [2.0, 0.0, 40.0, 20.0, 0.0]


def test_restoring_force_form_uses_the_input_alone():
    y = np.arange(10.0)
    x, t, names = lagged(y, 2, np.arange(10.0) * 10, stride=1, signal_lags=0)
    assert names == ["u[t-0]", "u[t-1]", "u[t-2]"]
    assert t[0] == 2.0 and list(x[0]) == [20.0, 10.0, 0.0]
    with pytest.raises(ValueError, match="input"):
        lagged(y, 2, None, signal_lags=0)


def test_held_out_blocks_spread_over_the_whole_record():
    m = holdout_mask(1000, Settings())
    assert m.mean() == pytest.approx(0.25, abs=0.01)
    thirds = np.array_split(m, 3)
    assert all(0.1 < part.mean() < 0.4 for part in thirds)  # every part of the record is validated


def test_a_linear_ar_process_scores_low_and_a_nonlinear_one_high_reproducibly():
    rng = np.random.default_rng(1)
    e = rng.normal(size=3000)
    lin = np.zeros(3000)
    non = np.zeros(3000)
    for t in range(2, 3000):
        lin[t] = 1.2 * lin[t - 1] - 0.5 * lin[t - 2] + e[t]
        non[t] = 1.2 * non[t - 1] - 0.5 * non[t - 2] - 0.6 * np.tanh(3 * non[t - 1]) + e[t]
    s = Settings(lags=4)
    a, b = score(lin, settings=s), score(non, settings=s)
    assert a.grad_std < 0.5 * b.grad_std
    assert score(lin, settings=s).grad_std == a.grad_std  # reproducible for a given seed
    first = a.per_input[0]
    # input and output are the same standardised series, so the mean gradient with respect to the
    # first lag is the AR coefficient itself
    assert first["mean"] == pytest.approx(1.2, abs=0.1)


def test_a_target_the_model_cannot_explain_is_flagged(tmp_path, capsys):
    rng = np.random.default_rng(3)
    p = tmp_path / "noise.csv"
    p.write_text("u,y\n" + "\n".join(f"{a},{b}" for a, b in rng.normal(size=(1500, 2))))
    out = tmp_path / "o.json"
    assert main(["nonlinearity", str(p), "--signal", "y", "--input", "u", "--signal-lags", "0", "--lags", "3",
                 "--seeds", "1", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["validation_nmse"] > 0.9 and d["linear_nmse"] > 0.9 and "noise" in d["warning"]
    assert "warning" in capsys.readouterr().err


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="too few"):
        score(np.zeros(30))
    with pytest.raises(ValueError, match="non-finite"):
        score(np.r_[np.zeros(200), np.nan])


def test_simulated_frame_linear_states_score_below_bumper_states_and_rise_as_the_gap_closes():
    states = [frame.STATES[0], frame.STATES[4], frame.STATES[6], frame.STATES[8], frame.STATES[10]]
    s = Settings(seeds=(0,))
    rows = []
    for st in states:
        d = frame.simulate(st)
        rows.append((st.gap_mm, score(d["acc_3"], d["force"], s).grad_std))
    linear = [g for gap, g in rows if gap is None]
    bumper = [(gap, g) for gap, g in rows if gap is not None]
    assert max(linear) < min(g for _, g in bumper)
    rho = stats.spearmanr([gap for gap, _ in bumper], [g for _, g in bumper])[0]
    assert rho <= -0.9


def test_baselines_agree_with_the_gradient_method_on_the_frame():
    base = frame.simulate(frame.STATES[0])
    mass = frame.simulate(frame.STATES[2])
    bump = frame.simulate(frame.STATES[10])
    assert baselines.ar_residual_ratio(base["acc_3"], base["acc_3"]) == pytest.approx(1.0)
    assert 0.8 < baselines.ar_residual_ratio(mass["acc_3"], base["acc_3"]) < 1.2
    assert baselines.ar_residual_ratio(bump["acc_3"], base["acc_3"]) > 5.0
    lin = baselines.coherence_deficit(base["force"], base["acc_3"], frame.FS, (20, 150))
    non = baselines.coherence_deficit(bump["force"], bump["acc_3"], frame.FS, (20, 150))
    assert lin < 0.2 < 0.5 < non


def test_cli_names_a_missing_column_a_bad_value_and_a_missing_input(tmp_path, capsys):
    p = tmp_path / "x.csv"
    p.write_text("a,b\n" + "\n".join(f"{i},{i * 2}" for i in range(100)) + "\n3,oops\n")
    o = str(tmp_path / "o.json")
    assert main(["nonlinearity", str(p), "--signal", "c", "--json", o]) == 2
    assert "no column 'c'" in capsys.readouterr().err
    assert main(["nonlinearity", str(p), "--signal", "b", "--json", o]) == 2
    assert "column 'b' holds a value that is not a number" in capsys.readouterr().err
    assert main(["nonlinearity", str(p), "--signal", "a", "--signal-lags", "0", "--json", o]) == 2
    assert "input" in capsys.readouterr().err


def _specimen_score(path, tmp_path, name) -> dict:
    out = tmp_path / f"{name}.json"
    assert main(["nonlinearity", str(path), "--specimen", "--seeds", "2", "--json", str(out)]) == 0
    return json.loads(out.read_text())


def test_virtual_records_contact_scores_far_above_free_flight(tmp_path):
    """The deterministic harness: one trial each, the ground at 13 mm and out of reach (50 mm)."""
    scores = {}
    for name, gap in (("contact", 0.013), ("free", 0.05)):
        rec = tmp_path / f"{name}.csv"
        assert main(["virtual", "--actuator", "kr16", "--trials", "1", "--record", str(rec),
                     "--set", f"specimen.gap_m={gap}", "--json", str(tmp_path / f"{name}_v.json")]) == 0
        scores[name] = _specimen_score(rec, tmp_path, name)
    c, f = scores["contact"], scores["free"]
    assert c["grad_std"] > 5 * f["grad_std"]
    # the network explains the contact run where no linear model can; free flight is linear
    assert c["validation_nmse"] < 0.1 * c["linear_nmse"]
    assert f["linear_nmse"] < 0.01


def test_bench_nonlinearity_reports_the_time_per_record():
    from rthshil.bench.nonlinearity import run

    out = run(repeat=1, settings=Settings(seeds=(0,), max_iter=30), states=("baseline",))
    row = out["records"][0]
    assert row["samples"] == 8192 and row["state"] == "baseline"
    assert 0 < row["score_s_min"] <= row["score_s_median"] and out["score_s_per_record"] == row["score_s_min"]


def test_the_binned_density_is_the_gaussian_kde_and_finds_the_same_modes():
    from scipy import stats

    from rthshil.analysis.nonlinearity import density, modes

    rng = np.random.default_rng(5)
    for k in (1, 2, 3):
        v = np.concatenate([rng.normal(4.0 * i, 0.5 + 0.3 * i, 6000 // k) for i in range(k)])
        xs = np.linspace(v.min(), v.max(), 256)
        direct = stats.gaussian_kde(v)(xs)
        assert np.max(np.abs(density(v, xs) - direct)) < 1e-3 * direct.max()
        assert modes(v) == k


def test_the_score_is_the_same_for_any_blas_thread_count_and_any_number_of_workers():
    import json
    import os
    import subprocess
    import sys

    code = ("import json\n"
            "from dataclasses import replace\n"
            "import numpy as np\n"
            "from rthshil.analysis.nonlinearity import Settings, score\n"
            "rng = np.random.default_rng(0)\n"
            "u = rng.normal(size=3000)\n"
            "y = np.convolve(u, [0.5, 0.3, 0.1], 'same') + 0.2 * np.tanh(3 * u)\n"
            "out = [score(y, u, replace(Settings(max_iter=150), workers=w)).grad_std for w in (1, 2)]\n"
            "print(json.dumps(out))\n")
    results = []
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
        assert p.returncode == 0, p.stderr
        results.append(json.loads(p.stdout))
    assert results[0][0] == results[0][1] == results[1][0] == results[1][1]
