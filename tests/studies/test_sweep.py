"""rthshil sweep: the grid, parallel points equal to single campaigns, resuming, errors, Dask."""

import csv
import json
import subprocess
import sys

import pytest

from rthshil.base.config import ConfigError
from rthshil.studies.grid import Store
from rthshil.studies.sweep import load_grid, point_key, run_point, run_sweep
from rthshil.studies.virtual import run_campaign
from rthshil.transfer.settings import TransferSettings

GRID = '''scenario = "kist-table1"
trials = 3
actuators = ["second-order"]
delays_ms = [10.0, 20.0]
[grid]
"ilc.q_cut_hz" = [2.0, 4.0]
'''


def _grid(tmp_path, text=GRID):
    path = tmp_path / "grid.toml"
    path.write_text(text)
    return load_grid(path)


def test_a_point_is_the_campaign_it_names(tmp_path, table1):
    from rthshil.model.overrides import apply_overrides

    grid = _grid(tmp_path)
    assert len(grid.points()) == 4
    point = grid.points()[1]
    got = run_point(grid.scenario, grid.trials, point)
    sc = apply_overrides(table1, {"ilc.q_cut_hz": point["ilc.q_cut_hz"]})
    tau = point["delay_ms"] * 1e-3
    want = run_campaign(sc, TransferSettings(tau, tau, "second-order", {}), 3, with_reference=False)
    assert got["e_rms_rel_first"] == want.trials[0].e_rms_rel and got["e_rms_rel_last"] == want.trials[-1].e_rms_rel
    assert got["error"] is None


def test_a_sweep_in_two_workers_writes_one_tidy_table_and_resumes(tmp_path):
    grid = _grid(tmp_path)
    out = tmp_path / "out"
    s1 = run_sweep(grid, out, workers=2)
    assert (s1["points"], s1["run"], s1["skipped_done"], s1["errors"]) == (4, 4, 0, 0)
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and {r["delay_ms"] for r in rows} == {"10.0", "20.0"}
    doc = json.loads((out / "results.json").read_text())
    assert doc["columns"][:3] == ["actuator", "delay_ms", "ilc.q_cut_hz"] and len(doc["rows"]) == 4
    assert s1["figures"] and all(p.endswith(".png") for p in s1["figures"])
    # the same figures as one process would give, point by point
    for row in doc["rows"]:
        point = {k: row[k] for k in ("actuator", "delay_ms", "ilc.q_cut_hz")}
        assert run_point(grid.scenario, grid.trials, point)["e_rms_rel_last"] == row["e_rms_rel_last"]
    # a sweep run again skips what is done; a point lost (and a line cut short by a kill) runs again
    lines = (out / "points.jsonl").read_text().splitlines()
    (out / "points.jsonl").write_text("\n".join(lines[:2]) + "\n" + lines[2][:20] + "\n")
    s2 = run_sweep(grid, out, workers=1)
    assert (s2["run"], s2["skipped_done"]) == (2, 2)
    assert len(Store(out).done) == 4


def test_a_point_that_fails_is_recorded_with_its_error_and_the_exit_code_says_so(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(GRID.replace('"ilc.q_cut_hz" = [2.0, 4.0]', '"ilc.q_cut_hz" = [2.0, -1.0]').replace(
        "delays_ms = [10.0, 20.0]", "delays_ms = [10.0]"))
    p = subprocess.run([sys.executable, "-m", "rthshil", "sweep", str(path), "--out", str(tmp_path / "o"),
                        "--workers", "1", "--quiet", "--json", "-"], capture_output=True, text=True, timeout=600)
    assert p.returncode == 1, p.stderr
    summary = json.loads(p.stdout)
    assert summary["errors"] == 1
    rows = json.loads((tmp_path / "o" / "results.json").read_text())["rows"]
    bad = [r for r in rows if r["error"]]
    assert len(bad) == 1 and "q_cut_hz" in bad[0]["error"] and bad[0]["e_rms_rel_last"] is None


@pytest.mark.parametrize("text, message", [
    ("colour = 1\n" + GRID, "unknown key(s) colour"),
    (GRID.replace('"ilc.q_cut_hz"', '"ilc.q_cutt_hz"'), "q_cutt_hz"),
    (GRID.replace('"second-order"', '"kr17"'), "unknown actuator 'kr17'"),
    (GRID.replace("trials = 3", "trials = 0"), "trials must be a positive"),
    (GRID.replace("[2.0, 4.0]", "[]"), "non-empty list"),
    (GRID.replace("[10.0, 20.0]", "[-5.0]"), "delays_ms must be zero or more"),
])
def test_a_grid_with_a_mistake_is_refused_before_anything_runs(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        _grid(tmp_path, text)


def test_the_sweep_runs_on_a_dask_cluster_with_the_same_figures(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the cluster extra (pip install '.[cluster]')")
    grid = _grid(tmp_path)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        s = run_sweep(grid, tmp_path / "dask", scheduler=c.scheduler_address)
    assert (s["run"], s["errors"]) == (4, 0)
    dask_rows = json.loads((tmp_path / "dask" / "results.json").read_text())["rows"]
    for row in dask_rows:
        point = {k: row[k] for k in ("actuator", "delay_ms", "ilc.q_cut_hz")}
        assert run_point(grid.scenario, grid.trials, point)["e_rms_rel_last"] == row["e_rms_rel_last"]
    assert point_key(grid.scenario, grid.trials, grid.points()[0]) != point_key(grid.scenario, grid.trials, grid.points()[1])


def test_no_scheduler_answering_is_a_config_error(tmp_path):
    pytest.importorskip("distributed", reason="the cluster extra (pip install '.[cluster]')")
    with pytest.raises(ConfigError, match="no Dask scheduler answers"):
        run_sweep(_grid(tmp_path), tmp_path / "x", scheduler="tcp://127.0.0.1:9")


def test_seeds_are_an_axis_of_the_controllers_noise(tmp_path):
    grid = _grid(tmp_path, 'scenario = "kist-table2-experiment"\ntrials = 1\nseeds = [0, 1, 2]\n')
    points = grid.points()
    assert [p["transfer.controller.seed"] for p in points] == [0, 1, 2]
    assert all(p["actuator"] is None and p["delay_ms"] is None for p in points)  # the scenario's [transfer]
    a, b = (run_point(grid.scenario, 1, p) for p in points[:2])
    assert a["error"] is None and b["error"] is None
    assert a["e_rms_rel_first"] != b["e_rms_rel_first"]  # another seed, other noise and delays
    assert run_point(grid.scenario, 1, points[0])["e_rms_rel_first"] == a["e_rms_rel_first"]  # repeatable
    assert len(a["e_rms_rel_curve"]) == 1 and "contact_onset_error_ms" in a


@pytest.mark.parametrize("seeds", ["[-1]", "[]", '["a"]', "3"])
def test_bad_seeds_are_refused(tmp_path, seeds):
    with pytest.raises(ConfigError, match="seeds"):
        _grid(tmp_path, f'scenario = "kist-table1"\nseeds = {seeds}\n')
