"""deploy/: the shipped cell configuration passes rthshil doctor; broken copies fail, naming what broke."""

import shutil
from pathlib import Path

import pytest

from rthshil.cli import main

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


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


