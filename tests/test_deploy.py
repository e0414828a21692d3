"""deploy/: the shipped cell configuration passes rthshil doctor; broken copies fail, naming what broke."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rthshil.cli import main

DEPLOY = Path(__file__).parent.parent / "deploy"


def _copy(tmp_path):
    dst = tmp_path / "deploy"
    shutil.copytree(DEPLOY, dst)
    return dst


def test_the_shipped_configuration_passes_doctor_offline(capsys):
    assert main(["doctor", "--config", str(DEPLOY / "rthshil.toml"), "--offline"]) == 0
    assert "no problems" in capsys.readouterr().out


@pytest.mark.parametrize("file, old, new, message", [
    ("krc4/RTHS_RSI_ETHERNET.xml", "<SENTYPE>ImFree</SENTYPE>", "<SENTYPE>ImFree2</SENTYPE>", "SENTYPE"),
    ("krc4/RTHS_RSI_ETHERNET.xml", "<PORT>49152</PORT>", "<PORT>49153</PORT>", "port"),
    ("krc4/RTHS_RSI_ETHERNET.xml", 'TAG="RKorr.Z"', 'TAG="RKorr.ZZ"', "RKorr.Z"),
    ("krc4/RTHS_RSI_ETHERNET.xml", 'TAG="Stop" TYPE="BOOL"', 'TAG="Stop" TYPE="LONG"', "Stop has TYPE LONG"),
    ("krc4/RTHS_RSI.src", "RSI_ON(#ABSOLUTE, #IPO_FAST)", "RSI_ON(#RELATIVE, #IPO_FAST)", "RSI_ON(#RELATIVE)"),
    ("krc4/RTHS_RSI.src", "RSI_ON(#ABSOLUTE, #IPO_FAST)", "RSI_ON(#ABSOLUTE, #IPO)", "12 ms cycle"),
    ("krc4/RTHS_RSI.rsix", 'FromPort="2" To="POSCORR1" ToPort="CorrZ"', 'FromPort="3" To="POSCORR1" ToPort="CorrZ"',
     "RKorr.Z (INDX 3) is not wired"),
    ("krc4/RTHS_RSI.rsix", 'Name="UpperLimZ" Value="50"', 'Name="UpperLimZ" Value="10"', "POSCORR Z limits"),
    ("rthshil.toml", 'sentype = "ImFree"', 'sentypo = "ImFree"', "unknown key 'server.sentypo'"),
])
def test_a_changed_copy_fails_and_names_the_change(tmp_path, capsys, file, old, new, message):
    d = _copy(tmp_path)
    path = d / file
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    assert main(["doctor", "--config", str(d / "rthshil.toml"), "--offline"]) == 1
    out = capsys.readouterr().out
    assert "PROBLEM" in out and message in out


def test_a_copied_deploy_folder_works_where_it_lands(tmp_path, capsys):
    d = _copy(tmp_path)
    assert main(["doctor", "--config", str(d / "rthshil.toml"), "--offline"]) == 0
    assert str(d / "krc4") in capsys.readouterr().out


def test_the_shipped_configuration_runs_against_the_emulator_unchanged(tmp_path):
    out = tmp_path / "serve.json"
    server = subprocess.Popen([sys.executable, "-m", "rthshil", "serve", "--task", "sine", "--config",
                               str(DEPLOY / "rthshil.toml"), "--robot", "127.0.0.1", "--can", "virtual:cell",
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
