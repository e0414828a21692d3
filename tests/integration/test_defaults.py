"""Defaults follow from what was chosen, and a refusal names the option that fixes it."""

import json

import pytest

from rthshil.base.config import ConfigError
from rthshil.cli import main
from rthshil.lab.loopback import loopback_transfer
from rthshil.model.overrides import apply_overrides
from rthshil.model.period import CommandPeriod
from rthshil.protocol.ethernet import default_config_path
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.settings import TransferSettings


def test_the_loopbacks_default_delay_follows_the_cycle(table1):
    at12 = loopback_transfer(table1, None, None, None, CommandPeriod(0.012))
    assert (at12.pre_delay_s, at12.post_delay_s) == (0.012, 0.012)  # one #IPO cycle, not the 10 ms that would refuse
    at4 = loopback_transfer(table1, None, None, None, CommandPeriod(0.004))
    assert (at4.pre_delay_s, at4.post_delay_s) == (0.010, 0.010)
    with pytest.raises(ConfigError, match=r"--delay-ms\) must be at least one cycle \(12 ms\)"):
        loopback_transfer(table1, None, 0.010, None, CommandPeriod(0.012))  # asked for: refused, named


@pytest.mark.parametrize("kind", ["extrapolation", "ats"])
def test_a_compensator_compensates_the_transfer_systems_own_delay_by_default(table1, kind):
    sc = apply_overrides(table1, {"compensator.kind": kind})
    exp = VirtualExperiment(sc, TransferSettings(0.030, 0.030, "second-order"))
    assert exp.scenario.compensator.delay_s == pytest.approx(0.060)  # the round trip, not a fixed 20 ms
    given = VirtualExperiment(apply_overrides(sc, {"compensator.delay_s": 0.02}), TransferSettings(0.03, 0.03))
    assert given.scenario.compensator.delay_s == 0.02  # what the scenario says stands


def test_a_compensator_against_a_real_robot_needs_its_measured_delay(tmp_path, capsys):
    scenario = tmp_path / "comp.toml"
    scenario.write_text('name = "comp"\n[compensator]\nkind = "extrapolation"\n')
    assert main(["serve", "--task", "rths", "--scenario", str(scenario), "--listen", "127.0.0.1:0",
                 "--can", "virtual:x", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "compensator.delay_s" in err and "rthshil bench latency" in err


def test_a_sine_on_an_axis_config_is_told_about_axes(capsys):
    assert main(["serve", "--task", "sine", "--ethernet-config", str(default_config_path("axis")),
                 "--listen", "127.0.0.1:0", "--duration", "1"]) == 2
    assert "--axes A1" in capsys.readouterr().err


def test_the_emulators_default_robot_follows_its_config(tmp_path, capsys):
    """An Ethernet config of axis corrections moves an arm's joints: the default robot is the KR16."""
    import rsi_emulator.cli

    out = tmp_path / "emu.json"
    code = rsi_emulator.cli.main(["--ethernet-config", str(default_config_path("axis")), "--server", "127.0.0.1:9",
                                  "--duration", "0.05", "--json", str(out)])
    assert code == 0 and json.loads(out.read_text())["actuator"] == "kr16"
    assert rsi_emulator.cli.main(["--ethernet-config", str(default_config_path("axis")), "--actuator", "ideal",
                                  "--server", "127.0.0.1:9", "--duration", "0.05"]) == 2
    assert "--actuator kr16" in capsys.readouterr().err
