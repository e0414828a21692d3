"""Axis corrections (AK.A1..A6): the setup the ROS drivers use, end to end."""

import json
import re

import numpy as np
import pytest

from rthshil.protocol.ethernet import default_config_path, load_ethernet_config

from ..helpers.udppeers import answer_emulator

AK = default_config_path("axis")


def test_the_shipped_axis_config_is_an_axis_setup():
    cfg = load_ethernet_config(AK)
    assert cfg.correction_space() == "axis" and load_ethernet_config().correction_space() == "cartesian"
    assert [t for t in cfg.receive_tags() if t.startswith("AK.")] == [f"AK.A{i}" for i in range(1, 7)]


def test_flange_ik_moves_the_flange_by_the_offset_and_holds_the_orientation():
    import pinocchio as pin

    from rthshil.transfer.arms import FlangeIK, load_arm, start_pose

    q0 = start_pose("kr16")
    ik = FlangeIK("kr16", q0)
    model, fid = load_arm("kr16")
    data = model.createData()
    for dz in (0.0, -0.01, -0.02, 0.015):
        dq = ik.offset(0.002, 0.0, dz)
        pin.framesForwardKinematics(model, data, q0 + dq)  # an independent forward kinematics
        pose = data.oMf[fid]
        assert pose.translation == pytest.approx(ik.p0 + (0.002, 0.0, dz), abs=1e-8)
        assert np.abs(pin.log3(ik.r0 @ pose.rotation.T)).max() < 1e-8


def test_axis_motion_needs_an_arm():
    from rthshil.transfer.plant import JointMotion

    with pytest.raises(ValueError, match="has none"):
        JointMotion("second-order")


def _peer_emulator(ak_values, cycles=60):
    """A server written from the formats, answering the emulator with fixed AK values."""
    ak = " ".join(f'A{i + 1}="{v}"' for i, v in enumerate(ak_values))
    out, seen = answer_emulator(["--ethernet-config", str(AK), "--actuator", "kr16", "--duration", str(cycles * 0.004)],
                                f"<EStr>p</EStr><AK {ak}/><Stop>0</Stop>", 3.0)
    return json.loads(out), (seen[-1] if seen else None)


def test_the_emulator_clamps_axis_corrections_at_axiscorr_and_stops_at_axiscorrmon():
    summary, last = _peer_emulator([11.0, 0, 0, 0, 0, 0])  # beyond AXISCORR (10 deg), within AXISCORRMON (12)
    aspos = dict(re.findall(r'(A\d)="([-0-9.]+)"', re.search(r"<ASPos ([^/]*)/>", last).group(1)))
    assert summary["exit_code"] == 0 and "RSI_OFF" in summary["stop"]
    assert float(aspos["A1"]) == pytest.approx(0.0 + 10.0, abs=1e-3)  # the KR16's start pose has A1 = 0
    summary2, _ = _peer_emulator([13.0, 0, 0, 0, 0, 0])
    assert summary2["exit_code"] == 2 and "AXISCORRMON" in summary2["stop"] and "A1" in summary2["stop"]


