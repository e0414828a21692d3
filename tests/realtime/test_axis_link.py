"""Axis corrections (AK.A1..A6): the setup the ROS drivers use, end to end."""

import asyncio
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from rthshil.protocol.ethernet import default_config_path, load_ethernet_config
from rthshil.rsi.runner import ServerRunner
from rthshil.rsi.server import RsiServer
from rthshil.rsi.settings import SineSettings
from rthshil.rsi.tasks import SineTask
from rthshil.transfer.settings import TransferSettings

from ..helpers.roomy import ROOMY_HEALTH

AK = default_config_path("axis")


async def _sine_against_the_emulator(axes, amplitude_deg):
    task = SineTask(SineSettings(axes=axes, amplitude_deg=amplitude_deg, axis_frequency_hz=0.5, duration_s=4.0,
                                 ramp_s=0.5))
    server = RsiServer(load_ethernet_config(AK), task, "127.0.0.1")
    runner = ServerRunner(server, "127.0.0.1", 0, status_log=False)
    port = await runner.start()
    emu = subprocess.Popen([sys.executable, "-m", "rsi_emulator", "--server", f"127.0.0.1:{port}", "--ethernet-config",
                            str(AK), "--actuator", "kr16", "--duration", "4.5", "--json", "-"],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    summary = await runner.run(stop_when=lambda: emu.poll() is not None)
    out, _ = await asyncio.to_thread(emu.communicate, timeout=30)
    return task, summary, json.loads(out)


def test_a_joint_sine_on_a1_moves_a1_and_only_a1():
    task, summary, emu = asyncio.run(_sine_against_the_emulator(("A1",), 2.0))
    assert summary["fault"] is None and emu["counters"]["matched"] >= 0.9 * emu["cycles"]
    t = np.array([m[0] for m in task.measured_axes])
    joints = np.array([m[1:] for m in task.measured_axes])
    moved = joints - joints[0]
    cmd = np.array([c[1] for c in task.commanded])[: len(t)]
    # A1 follows the commanded sine, 16 + 16 ms and the joint servo later; the others stay
    assert np.ptp(moved[:, 0]) == pytest.approx(np.ptp(cmd), rel=0.1) and np.ptp(cmd) > 3.0
    assert np.abs(moved[:, 1:]).max() < 1e-6
    lag = np.argmax(np.correlate(moved[:, 0] - moved[:, 0].mean(), cmd - cmd.mean(), "full")) - (len(t) - 1)
    # AIPos is the joints' state when the datagram leaves: behind the command by the 16 ms
    # pre-processing delay (less the cycle the reply waits) and the joint servo's lag
    assert 2 <= lag <= 12


def test_an_rths_trial_through_axis_corrections_agrees_with_the_cartesian_one(table1):
    from rthshil.lab.loopback import run_loopback

    cart = asyncio.run(run_loopback(table1, TransferSettings(0.01, 0.01, "kr16"), 1, settle_s=0.3, return_s=0.0,
                                    health=ROOMY_HEALTH)).as_dict()
    axis = asyncio.run(run_loopback(table1, TransferSettings(0.01, 0.01, "kr16"), 1, settle_s=0.3, return_s=0.0, space="axis",
                                    health=ROOMY_HEALTH)).as_dict()
    assert axis["fault"] is None and cart["fault"] is None
    e_c = [t["e_rms_rel"] for t in cart["trials"] if t["learned"]][0]
    e_a = [t["e_rms_rel"] for t in axis["trials"] if t["learned"]][0]
    assert abs(e_a / e_c - 1.0) < 0.10
    assert axis["server"]["rejected"] == {} and axis["emulator"]["max_applied_step_mm"] <= 0.1 + 1e-4  # deg per cycle


def test_serve_cli_runs_a_joint_sine_on_an_axis_config(tmp_path):
    out = tmp_path / "serve.json"
    server = subprocess.Popen([sys.executable, "-m", "rthshil", "serve", "--task", "sine", "--axes", "A1",
                               "--ethernet-config", str(AK), "--listen", "127.0.0.1:0", "--duration", "3",
                               "--json", str(out)], stderr=subprocess.PIPE, text=True)
    port = int(re.search(r"on 127\.0\.0\.1:(\d+)", server.stderr.readline()).group(1))
    emu = subprocess.run([sys.executable, "-m", "rsi_emulator", "--server", f"127.0.0.1:{port}", "--ethernet-config",
                          str(AK), "--actuator", "kr16", "--duration", "1.5", "--json", "-"],
                         capture_output=True, text=True, timeout=60)
    server.wait(timeout=30)
    d, e = json.loads(out.read_text()), json.loads(emu.stdout)
    assert e["counters"]["matched"] >= 0.9 * e["cycles"] and d["replies"] >= 300
    # (a socket error or two: the emulator's port closes while the server still answers)
    assert d["task"]["axes"] == ["A1"] and set(d["rejected"]) <= {"socket_error"}
    assert e["max_applied_step_mm"] > 0  # the joint moved (deg per cycle here)
