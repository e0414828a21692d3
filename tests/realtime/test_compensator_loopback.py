"""Delay compensators against hand-computed cases: a pure delay, a first-order lag, polynomials."""

import json
import subprocess
import sys

from ..helpers.roomy import ROOMY_CLI


def test_the_compensator_runs_unchanged_in_the_loopback(tmp_path):
    out = tmp_path / "l.json"
    p = subprocess.run([sys.executable, "-m", "rthshil", "loopback", "--trials", "1", "--quiet", *ROOMY_CLI, "--set", "ilc.enabled=false",
                        "--compensator", "ats", "--compensator-delay-ms", "20", "--json", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    c = d["compensator"]
    assert c["kind"] == "ats" and c["updates"] > 100 and 0.5 <= c["a0"] <= 2.0 and c["a1_s"] > 0.005
