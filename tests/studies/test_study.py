"""rthshil study kuka-experiment: the realistic KR C4 reproduces the paper's failure, and the study runs."""

import json
import subprocess
import sys

import pytest

from rthshil.model.overrides import apply_overrides
from rthshil.model.scenario import load_scenario
from rthshil.studies.study import CONFIGS, Config, markdown, run_study, write_outputs
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.settings import TransferSettings


def _campaign(trials, **changes):
    sc = load_scenario("kist-table2-experiment")
    sc = apply_overrides(sc, changes) if changes else sc
    return VirtualExperiment(sc, TransferSettings.of(sc)).run(trials)


def test_the_experiment_scenario_fails_as_the_paper_did():
    base = _campaign(8)
    e = [t.e_rms_rel for t in base.trials]
    assert min(e) > 0.8 * e[0]  # near-flat: the scalar Q of 0.85 and Lp 0.04 learn almost nothing
    down, up = base.trials[0].e_rms_moving_down_m, base.trials[0].e_rms_moving_up_m
    assert up > 1.3 * down  # larger error while the arm works against gravity
    no_npc = _campaign(2, **{"npc.enabled": False})
    # without NPC the contact phase oscillates: tens of times the tracking error
    assert no_npc.trials[-1].e_rms_rel > 10 * e[-1]


def test_the_study_writes_its_rows_and_resumes(tmp_path):
    configs = (Config("baseline", {}, "Table 2"), Config("no-kp", {"kp": 0.0}, "P off"))
    study = run_study(tmp_path, trials=2, seeds=2, workers=1, configs=configs)
    rows = {r["name"]: r for r in study["rows"]}
    assert set(rows) == {"baseline", "no-kp"} and all(r["seeds"] == 2 for r in rows.values())
    for r in rows.values():
        assert {"changes", "e_rms_rel_first", "e_rms_rel_last", "ratio", "npc_max_force_n",
                "contact_onset_error_ms"} <= set(r)
        assert r["ratio"] == pytest.approx(r["e_rms_rel_first"] / r["e_rms_rel_last"])
        assert len(r["e_rms_rel_curve"]) == 2
    lines = (tmp_path / "points.jsonl").read_text().splitlines()
    assert len(lines) == 4
    again = run_study(tmp_path, trials=2, seeds=2, workers=1, configs=configs)  # nothing runs again
    assert (tmp_path / "points.jsonl").read_text().splitlines() == lines and again["rows"] == study["rows"]
    files = write_outputs(study, tmp_path)
    doc = json.loads((tmp_path / "study.json").read_text())
    assert [r["name"] for r in doc["rows"]] == ["baseline", "no-kp"]
    assert "| no-kp | kp=0.0 |" in markdown(study) and files["markdown"].endswith("study.md")


def test_the_study_names_the_baseline_and_the_best():
    names = [c.name for c in CONFIGS]
    assert names[0] == "baseline" and "best" in names and len(set(names)) == len(names)
    sc = load_scenario("kist-table2-experiment")
    for c in CONFIGS:  # every change names a real scenario field with a valid value
        apply_overrides(sc, c.changes) if c.changes else sc


def test_the_cli_refuses_an_unknown_configuration(tmp_path):
    p = subprocess.run([sys.executable, "-m", "rthshil", "study", "kuka-experiment", "--only", "nonsense",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 2 and "nonsense" in p.stderr and "Traceback" not in p.stderr


def test_the_symptoms_are_measured_on_the_baseline():
    from rthshil.studies.study import symptoms

    s = symptoms(trials=1)
    base, no_npc = s["baseline"], s["no_npc"]
    # z'meas rings in the contact window far more than the reference does, and more there than before it
    assert base["zmeas_ringing_mm"]["contact_1.2_to_2_s"] > 5 * base["reference_ringing_mm"]["contact_1.2_to_2_s"]
    assert base["zmeas_ringing_mm"]["contact_1.2_to_2_s"] > 10 * base["zmeas_ringing_mm"]["before_1.2_s"]
    assert base["e_rms_moving_up_mm"] > base["e_rms_moving_down_mm"]
    assert no_npc["e_max_mm"] > 10 * base["e_max_mm"]
    assert base["contact_onset_error_ms"] > 20.0  # late: the 1 mm start-pose error
