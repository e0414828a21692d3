import json
import subprocess
import sys

import numpy as np
import pytest

from rthshil.cli import main


def test_reference_cli_writes_the_csv_columns(tmp_path):
    csv = tmp_path / "ref.csv"
    out = tmp_path / "ref.json"
    assert main(["reference", "--scenario", "kist-table1", "--method", "LSODA", "--csv", str(csv), "--json", str(out)]) == 0
    header = csv.read_text().splitlines()[0]
    assert header == "t,z,zdot,y,F"
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (4001, 5) and data[1, 0] == 0.001
    summary = json.loads(out.read_text())
    assert summary["contact_start_s"] == 1.194 and summary["contact_end_s"] == 2.783


def test_virtual_cli_json_fields_and_plots(tmp_path):
    pytest.importorskip("matplotlib", reason="the figures need the plot extra (matplotlib)")
    out = tmp_path / "v.json"
    plots = tmp_path / "plots"
    rc = main(["virtual", "--trials", "2", "--delay-ms", "10", "--quiet", "--json", str(out), "--plots", str(plots)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert [t["trial"] for t in d["trials"]] == [1, 2]
    for key in ("e_rms_rel", "e_max_m", "npc_max_force_n", "npc_energy_j"):
        assert all(np.isfinite(t[key]) for t in d["trials"])
    for key in ("z_meas_vs_ref_rms_m", "force_vs_ref_rms_n", "simulated_s", "wall_s"):
        assert d[key] > 0
    assert d["simulated_s"] == 8.0
    assert {p.name for p in plots.iterdir()} >= {"fig4_interface.png", "fig5b_convergence.png"}


def test_virtual_sweep_has_one_entry_per_delay(tmp_path):
    out = tmp_path / "s.json"
    assert main(["virtual", "--trials", "1", "--sweep-delays", "10,20:2", "--quiet", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert [r["pre_delay_ms"] for r in d["sweep"]] == [10.0, 20.0]
    assert "fQ,cut = 2 Hz" in d["sweep"][1]["label"]


def test_a_config_typo_is_a_clear_error_and_exit_code_2(tmp_path, capsys):
    rc = main(["virtual", "--trials", "1", "--set", "ilc.lpp=0.3", "--json", str(tmp_path / "x.json")])
    assert rc == 2
    assert "unknown key 'ilc.lpp'; did you mean 'lp'" in capsys.readouterr().err


def test_scenario_dump_is_a_loadable_starting_point(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "rthshil", "scenario", "--scenario", "kist-table2"],
                          capture_output=True, text=True, check=True)
    path = tmp_path / "mine.toml"
    path.write_text(proc.stdout)
    from rthshil.model.scenario import load_scenario

    assert load_scenario(path) == load_scenario("kist-table2")


def test_bench_virtual_splits_the_wall_time_into_startup_setup_and_trials(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "virtual", "--trials", "2", "--repeat", "1", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["simulated_s"] == pytest.approx(8.0)
    # the parts come from two clocks (this process's around the child, the child's own): the child's
    # time lies within the process's, its trials within its own, and each factor is simulated / its time
    run = doc["runs"][0]
    assert 0 < run["trials_wall_s"] < run["in_process_wall_s"] < run["process_wall_s"] == doc["process_wall_s"]
    assert doc["trials_s"] == run["trials_wall_s"] and doc["startup_s"] > 0.05  # Python and NumPy start
    assert doc["realtime_factor_trials_only"] == pytest.approx(8.0 / doc["trials_s"])
    assert doc["us_per_step"] == pytest.approx(doc["trials_s"] / 8000 * 1e6)
    assert doc["target_realtime_factor"] == 100.0
    assert doc["target_met"] == (doc["realtime_factor"] >= 100.0)
