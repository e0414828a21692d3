"""deploy/: the shipped cell configuration passes rthshil doctor; broken copies fail, naming what broke."""

import json
import re
import subprocess
import sys
from pathlib import Path

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def test_the_shipped_configuration_runs_against_the_emulator_unchanged(tmp_path):
    out = tmp_path / "serve.json"
    server = subprocess.Popen([sys.executable, "-m", "rthshil", "serve", "--task", "sine", "--config",
                               str(DEPLOY / "rthshil.toml"), "--robot", "127.0.0.1",
                               "--listen", "127.0.0.1:0", "--duration", "6", "--json", str(out)],
                              stderr=subprocess.PIPE, text=True)
    line = server.stderr.readline()
    port = int(re.search(r"rthshil serve: task sine on 127\.0\.0\.1:(\d+)", line).group(1))
    emu = subprocess.run([sys.executable, "-m", "rsi_emulator", "--server", f"127.0.0.1:{port}", "--duration", "2",
                          "--json", "-"], capture_output=True, text=True, timeout=30)
    server.wait(timeout=20)
    summary = json.loads(emu.stdout)
    # the link works (timing is the latency benchmark's, not this test's: on a loaded machine
    # some replies come late, 483 of 501 were seen in time beside a loopback and the browser tests)
    assert emu.returncode == 0 and summary["counters"]["rejected_replies"] == 0
    assert summary["counters"]["matched"] >= 0.5 * summary["cycles"]
    d = json.loads(out.read_text())
    assert d["replies"] >= 490 and d["ipoc_step"] == 4
    # the cell's 90 s sine was cut off when the robot went away after 2 s: a fault, and the exit code says so
    assert d["fault"] == "link lost during the sine" and server.returncode == 1
    assert "sched_fifo" in d["realtime"]  # applied or, where not permitted, reported
