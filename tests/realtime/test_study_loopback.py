"""rthshil study kuka-experiment: the realistic KR C4 reproduces the paper's failure, and the study runs."""

import json
import subprocess
import sys

from ..helpers.roomy import ROOMY_CLI


def test_the_loopback_runs_the_experiment_scenario_on_its_transfer_system(tmp_path):
    out = tmp_path / "l.json"
    p = subprocess.run([sys.executable, "-m", "rthshil", "loopback", "--scenario", "kist-table2-experiment",
                        "--trials", "1", "--quiet", *ROOMY_CLI, "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert (d["actuator"], d["pre_delay_ms"], d["post_delay_ms"]) == ("kr16", 16.0, 16.0)
    assert d["controller"]["start_pose_error_m"] == 0.001 and d["controller"]["clock_drift_ppm"] == 50.0
    assert d["emulator"]["actuator"] == "kr16" and len(d["trials"]) >= 1


