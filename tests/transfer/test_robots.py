"""Robot actuators: URDF kinematics, start pose, inverse kinematics, limits, motion models, Fig. 6."""

import math

import numpy as np
import pinocchio as pin
import pytest

from rthshil.cli import main
from rthshil.studies.virtual import VirtualExperiment
from rthshil.transfer.actuators import LimitViolation
from rthshil.transfer.arms import ArmActuator, load_arm, start_pose
from rthshil.transfer.settings import TransferSettings
from rthshil.transfer.stewart import StewartActuator


@pytest.mark.parametrize("name, expected", [("kr16", (1.768, 0.0, 0.640)), ("irb120", (0.374, 0.0, 0.630))])
def test_forward_kinematics_at_zero_matches_the_check_pose(name, expected):
    model, fid = load_arm(name)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    assert data.oMf[fid].translation == pytest.approx(expected, abs=1e-9)


def test_kr16_carries_kukas_masses_and_wrist_armature():
    model, _ = load_arm("kr16")
    masses = [model.inertias[i].mass for i in range(1, model.njoints)]
    assert masses[:4] == pytest.approx([84.207, 55.581, 35.648, 14.628])
    assert list(model.armature[4:]) == [0.01, 0.01]
    data = model.createData()
    m = pin.crba(model, data, start_pose("kr16"))
    assert np.all(np.linalg.eigvalsh(0.5 * (m + m.T)) > 0)  # the mass matrix is not singular


@pytest.mark.parametrize("name, position", [("kr16", (1.2, 0.0, 0.9)), ("irb120", (0.35, 0.0, 0.4))])
def test_start_pose_points_down_inside_limits_away_from_singularities(name, position):
    model, fid = load_arm(name)
    data = model.createData()
    q = start_pose(name)
    jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    pose = data.oMf[fid]
    assert pose.translation == pytest.approx(position, abs=1e-9)
    assert pose.rotation[:, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)
    span = model.upperPositionLimit - model.lowerPositionLimit
    assert np.all(q - model.lowerPositionLimit > 0.1 * span) and np.all(model.upperPositionLimit - q > 0.1 * span)
    assert np.linalg.svd(jac, compute_uv=False).min() > 0.05


@pytest.mark.parametrize("name", ["kr16", "irb120"])
def test_vertical_command_holds_orientation_and_horizontal_position(name):
    arm = ArmActuator(name, 0.001)
    arm.reset(0.11)
    for k in range(1, 201):
        arm.step(0.001, 0.11 - 0.02 * k / 200)  # 20 mm down in 0.2 s
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.q_ref)
    pose = data.oMf[arm.fid]
    assert pose.translation[:2] == pytest.approx(arm.pose_start.translation[:2], abs=1e-8)
    assert np.abs(pin.log3(pose.rotation @ arm.pose_start.rotation.T)).max() < 1e-8
    assert pose.translation[2] - arm.pose_start.translation[2] == pytest.approx(-0.02, abs=1e-8)
    assert arm.position == pytest.approx(0.09, abs=1e-4)


def test_limits_are_enforced_and_reported():
    arm = ArmActuator("kr16", 0.001)
    arm.reset(0.11)
    arm.step(0.001, 0.11 + 0.05)  # 5 cm in 1 ms: joint velocity limits
    assert arm.limit_violations >= 1
    assert np.all(np.abs((arm.q_ref - arm.q_start) / 0.001) <= arm.qd_max + 1e-9)
    arm.reset(0.11)
    with pytest.raises(LimitViolation, match="no inverse kinematics"):
        for k in range(1, 3001):
            arm.step(0.001, 0.11 + 3.0 * k / 3000)  # up 3 m: out of reach


@pytest.mark.parametrize("bad", [float("nan"), 0.11 + 5.0])
def test_a_failed_inverse_kinematics_leaves_the_arm_usable_after_a_reset(bad):
    arm = ArmActuator("kr16", 0.001)
    arm.reset(0.11)
    arm.step(0.001, 0.11)
    with pytest.raises(LimitViolation, match="no inverse kinematics"):
        arm.step(0.001, bad)
    arm.reset(0.11)  # the next trial: the Jacobian inverse of the failed solve is not reused
    fresh = ArmActuator("kr16", 0.001)
    fresh.reset(0.11)
    for k in range(1, 5):
        arm.step(0.001, 0.11 + 1e-5 * k)
        fresh.step(0.001, 0.11 + 1e-5 * k)
    assert np.isfinite(arm.q).all()
    assert arm.position == pytest.approx(fresh.position, abs=1e-12)


def _track(arm, seconds=4.0):
    arm.reset(0.11)
    errs = []
    for k in range(1, round(seconds * 1000) + 1):
        r = 0.11 - 0.005 * (1.0 - math.cos(2.0 * math.pi * 0.25 * k * 0.001))
        arm.step(0.001, r)
        errs.append(r - arm.position)
    return np.array(errs)


def test_independent_and_computed_torque_track_alike():
    e_ind = _track(ArmActuator("kr16", 0.001, "independent"), 1.0)
    e_ctc = _track(ArmActuator("kr16", 0.001, "computed-torque"), 1.0)
    assert np.max(np.abs(e_ind)) < 1e-6 and np.max(np.abs(e_ctc)) < 1e-6
    assert np.max(np.abs(e_ind - e_ctc)) < 1e-7


def test_pd_with_gravity_tracks_worse_against_gravity():
    e = _track(ArmActuator("kr16", 0.001, "pd"))
    down, up = np.abs(e[:2000]).max(), np.abs(e[2000:]).max()  # first half down, second half up
    assert up > 1.5 * down > 0


def test_stewart_kinematics_and_servo():
    st = StewartActuator(0.001)
    st.reset(0.1)
    for z in (0.08, 0.1, 0.12):
        assert st.heave(np.full(6, st.leg_length(z))) == pytest.approx(z, abs=1e-12)
    for _ in range(500):
        st.step(0.001, 0.105)
    assert st.position == pytest.approx(0.105, abs=1e-9) and abs(st.velocity) < 1e-9


@pytest.mark.parametrize("actuator", ["stewart", "irb120", "kr16"])
def test_fig6_every_actuator_converges_tenfold(table1, actuator):
    res = VirtualExperiment(table1, TransferSettings(0.01, 0.01, actuator)).run(20)
    e = [t.e_rms_rel for t in res.trials]
    assert len(e) == 20 and e[0] / min(e) >= 10.0 and res.fault is None
    assert 1e-4 < res.trials[0].e_max_m < 1e-3  # trial-1 errors of a few 1e-4 m


def test_pd_kr16_in_the_loop_errs_more_moving_up(table1):
    t = VirtualExperiment(table1, TransferSettings(0.01, 0.01, "kr16", {"motion_model": "pd"})).run(1).trials[0]
    assert t.e_rms_moving_up_m > 1.3 * t.e_rms_moving_down_m


def test_cli_compares_actuators_and_writes_fig6(tmp_path):
    pytest.importorskip("matplotlib", reason="the figures need the plot extra (matplotlib)")
    out, plots = tmp_path / "f6.json", tmp_path / "plots"
    assert main(["virtual", "--actuator", "stewart,ideal", "--trials", "1", "--quiet",
                 "--json", str(out), "--plots", str(plots)]) == 0
    names = {p.name for p in plots.iterdir()}
    assert {"fig6a_tracking_error.png", "fig6b_convergence.png"} <= names
    assert main(["virtual", "--actuator", "hydraulic", "--trials", "1", "--json", str(out)]) == 2
