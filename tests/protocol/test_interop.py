"""Interoperability with the RSI configs and peers labs already run (test peers written here from
the RSI formats, not with rthshil's codec)."""

import subprocess
import sys

import pytest

from rthshil.base.config import ConfigError
from rthshil.protocol.ethernet import load_ethernet_config

from ..conftest import DATA

KUKA = DATA / "kuka_example_ethernet.xml"


def test_kukas_example_config_with_technology_parameters_loads():
    cfg = load_ethernet_config(KUKA)
    tech = [c for c in cfg.send if c.element == "Tech"]
    assert tech[0].attributes == tuple(f"C1{i}" for i in range(1, 11))  # C11 .. C110
    assert [c.tag for c in cfg.receive if c.element == "Tech"] == ["DEF_Tech.T2"]


def test_an_unknown_runtime_tag_names_its_line(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text(KUKA.read_text().replace("DEF_Tech.C1", "DEF_Tech.C11"))
    with pytest.raises(ConfigError, match=r"bad\.xml:\d+: unknown runtime tag DEF_Tech\.C11"):
        load_ethernet_config(bad)


def test_doctor_reads_kukas_example_config(tmp_path, capsys):
    from rthshil.cli import main

    cell = tmp_path / "cell.toml"
    cell.write_text(f'[server]\nethernet_config = "{KUKA}"\n')
    main(["doctor", "--config", str(cell), "--offline"])
    out = capsys.readouterr().out
    assert "unknown runtime tag" not in out and "Traceback" not in out


@pytest.mark.parametrize("task", ["sine", "rths"])
def test_a_task_without_its_correction_channel_refuses_to_start_naming_the_element(tmp_path, task):
    from rthshil.protocol.ethernet import default_config_path

    # sine (X, Y, Z) on an axis-only config; rths on a config that receives no correction at all
    ak = tmp_path / "no_rkorr.xml"
    text = default_config_path().read_text()
    for axis, n in zip("XYZABC", range(1, 7)):
        text = text.replace(f'TAG="RKorr.{axis}"', f'TAG="AK.A{n}"' if task == "sine" else f'TAG="Out.{axis}"')
    ak.write_text(text)
    can = ["--can", "virtual:none"] if task == "rths" else []
    proc = subprocess.run([sys.executable, "-m", "rthshil", "serve", "--task", task, "--ethernet-config", str(ak),
                           "--listen", "127.0.0.1:0", *can, "--duration", "1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert f"the {task} task corrects through" in proc.stderr and '<ELEMENT TAG="RKorr.Z"' in proc.stderr
