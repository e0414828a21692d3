"""Industrial arms as actuators: KUKA KR 16-2 and ABB IRB 120 on Pinocchio.

The specimen hangs from the flange (frame ``tool0``). The interface displacement is the
flange's vertical position relative to the arm's *start pose*, shifted to the scenario's
interface height: ``z' = z0 + (p_z - p_z,start)``.

Armature (reflected rotor inertia, kg m^2): 0.01 on the KR16's A5 and A6 (its wrist links are
massless in KUKA's data) and on every IRB 120 joint (a small motor's rotor, about 1e-5 kg m^2,
through a gear of about 1:30 to 1:100). Without it the wrist's tiny inertias make the PD model
too stiff for a 1 ms step.

Start poses (flange pointing straight down, well inside the workspace, elbow bent, wrist away
from the A5 = 0 singularity): the poses that put ``tool0`` at

* KR16:   (1.20, 0, 0.90) m  (about 0.45 m inside the reach, A3 about 60 deg from stretched)
* IRB120: (0.35, 0, 0.40) m

with ``tool0``'s z-axis along -z. They are found once by inverse kinematics from a bent-elbow
guess; the tests hold their orientation, manipulability and limits.

Task space to joints (:class:`ArmActuator`): each 1 ms reference height becomes a target pose
(the start pose moved vertically; orientation and horizontal position held), solved by
Newton steps on ``J dq = [dp; log3(R_des R^T)]`` with the LOCAL_WORLD_ALIGNED frame Jacobian,
warm-started from the previous solution. Joint position and velocity limits of the URDF are
enforced on the references; every violation is counted (``limit_violations``) and logged once.
Reference velocities and accelerations are estimated by finite differences over one command
period (``command_steps`` 1 ms steps, 4 at 4 ms), as a robot controller must from the set-points
it receives.

Joint-space motion models (as MATLAB's ``jointSpaceMotionModel``):

* ``independent`` (the paper's choice): every joint an independent closed loop
  ``qdd = qdd_ref + wn^2 (q_ref - q) + 2 zeta wn (qd_ref - qd)``, no rigid-body dynamics.
  Defaults ``wn = 10 Hz`` (62.8 rad/s), ``zeta = 1``: MathWorks documents the natural
  frequency in Hz; their 2019 code squares 10 without 2 pi (1.6 Hz), a loop far softer than a
  real KR C4 axis. With the feed-forward terms the difference shows only in how fast estimation
  errors of the references die out. Integrated exactly per joint (references held over 1 ms).
* ``pd``: ``tau = Kp (q_ref - q) + Kd (qd_ref - qd) + g(q)`` (Kp = 100, Kd = 10, MATLAB's
  defaults) through the full forward dynamics (``pin.aba``, RK4 at 1 ms).
* ``computed-torque``: the independent error dynamics imposed through the full dynamics,
  ``tau = rnea(q, qd, qdd_cmd)``, then ``pin.aba`` (RK4 at 1 ms).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pinocchio as pin

from ..model.period import DEFAULT_PERIOD
from ..model.settings import MOTION_MODELS
from .actuators import InterfaceMotion, LimitViolation, servo_coefficients

log = logging.getLogger("rthshil.robot")



@dataclass(frozen=True)
class ArmSpec:
    name: str
    urdf: str
    start_position_m: tuple[float, float, float]
    guess_deg: tuple[float, ...]
    armature: tuple[float, ...]


ARMS: dict[str, ArmSpec] = {
    "kr16": ArmSpec("kr16", "kr16_2.urdf", (1.20, 0.0, 0.90), (0, -60, 60, 0, 90, 0),
                    (0, 0, 0, 0, 0.01, 0.01)),
    "irb120": ArmSpec("irb120", "irb120.urdf", (0.35, 0.0, 0.40), (0, 20, 20, 0, 50, 0),
                      (0.01, 0.01, 0.01, 0.01, 0.01, 0.01)),
}


def load_arm(name: str) -> tuple[pin.Model, int]:
    """The Pinocchio model of arm ``name`` and the frame id of its flange ``tool0``."""
    spec = ARMS[name]
    text = (resources.files("rthshil.transfer") / "robots" / spec.urdf).read_text()
    model = pin.buildModelFromXML(text)
    model.armature = np.array(spec.armature, dtype=float)
    return model, model.getFrameId("tool0")


def flange_down() -> np.ndarray:
    """Rotation of ``tool0`` pointing straight down: Ry(pi), z-axis along -z, x-axis along -x."""
    return pin.utils.rpyToMatrix(0.0, math.pi, 0.0)


def solve_pose(model: pin.Model, data: pin.Data, fid: int, q: np.ndarray, target: pin.SE3,
               iterations: int = 50, tol: float = 1e-12) -> tuple[np.ndarray, float]:
    """Newton steps towards ``target``; returns (q, final error norm)."""
    err = np.inf
    for _ in range(iterations):
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        m = data.oMf[fid]
        e = np.concatenate([target.translation - m.translation, pin.log3(target.rotation @ m.rotation.T)])
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        q = q + np.linalg.solve(jac + 1e-12 * np.eye(6), e)
    return q, err


def _within(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Every element of ``x`` in [lo, hi] (False for NaN), in floats: 0.65 us on six elements,
    where numpy's ``((x >= lo) & (x <= hi)).all()`` takes 1.5 us."""
    for v, a, b in zip(x.tolist(), lo.tolist(), hi.tolist()):
        if not a <= v <= b:
            return False
    return True


def start_pose(name: str) -> np.ndarray:
    """Joint angles (rad) of the arm's documented start pose."""
    spec = ARMS[name]
    model, fid = load_arm(name)
    target = pin.SE3(flange_down(), np.array(spec.start_position_m))
    q, err = solve_pose(model, model.createData(), fid, np.radians(spec.guess_deg), target)
    if err > 1e-9:
        raise RuntimeError(f"no start pose for {name}: IK residual {err:.2e}")
    return q


class ArmActuator(InterfaceMotion):
    """An arm moving the specimen vertically; ``position``/``velocity`` of the interface."""

    def __init__(self, name: str, dt: float, motion_model: str = "independent",
                 natural_frequency_hz: float = 10.0, damping_ratio: float = 1.0,
                 kp: float = 100.0, kd: float = 10.0, command_steps: int = DEFAULT_PERIOD.steps,
                 joint_bandwidth_hz: float = 0.0, gravity_compensation: float = 1.0):
        if motion_model not in MOTION_MODELS:
            raise ValueError(f"unknown motion model '{motion_model}' (choose from {', '.join(MOTION_MODELS)})")
        self.name = name
        self.motion_model = motion_model
        self.dt = dt
        self.model, self.fid = load_arm(name)
        self.data_ref = self.model.createData()
        self.data_act = self.model.createData()
        self.q_start = start_pose(name)
        pin.framesForwardKinematics(self.model, self.data_ref, self.q_start)
        self.pose_start = pin.SE3(self.data_ref.oMf[self.fid])
        self._p_start = self.pose_start.translation.copy()
        self._r_start = self.pose_start.rotation.copy()
        self._p_start_f = tuple(self._p_start.tolist())
        self._target = np.zeros(3)
        self._err = np.zeros(6)
        self._jinv = np.eye(6)
        self.q_lo, self.q_hi = self.model.lowerPositionLimit.copy(), self.model.upperPositionLimit.copy()
        self.qd_max = self.model.velocityLimit.copy()
        self._qd_lo = -self.qd_max
        self._x = np.zeros((5, 6))  # the independent model's step input, reused
        self.wn = 2.0 * math.pi * natural_frequency_hz
        self.zeta = damping_ratio
        self.kp, self.kd = kp, kd
        if joint_bandwidth_hz > 0.0:  # pd: each joint's gains scaled by its inertia at the start pose
            m = np.diag(pin.crba(self.model, self.data_act, self.q_start)).copy()
            w = 2.0 * math.pi * joint_bandwidth_hz
            self.kp, self.kd = m * w * w, m * 2.0 * damping_ratio * w
        if not 0.0 <= gravity_compensation <= 1.5:
            raise ValueError(f"gravity_compensation must lie in [0, 1.5], got {gravity_compensation}")
        self.gravity_compensation = gravity_compensation
        self.window = max(1, command_steps)  # the command period in steps: reference velocities over it
        self.limit_violations = 0
        if motion_model == "independent":
            self._coef = servo_coefficients(self.wn, self.zeta, dt)
        self._folded: tuple | None = None
        self.reset(0.0)

    # -- state ------------------------------------------------------------------------------
    def reset(self, z0: float) -> None:
        self.z0 = z0
        self.z_offset = z0 - float(self.pose_start.translation[2])
        self.q = self.q_start.copy()
        self.qd = np.zeros(6)
        self.q_ref = self.q_start.copy()
        self._qd_hist = [np.zeros(6)] * (self.window + 1)  # reference velocities, ring
        self._k = 0
        self._z = z0
        self._v = 0.0
        self.flange_velocity = pin.Motion.Zero()
        self.flange = self._p_start.copy()
        self.flange_rotation = self._r_start.copy()
        self._ik_age = 4  # the IK's first step takes a fresh Jacobian, not the last trial's inverse

    # -- one 1 kHz step ------------------------------------------------------------------------
    def joint_reference_offset(self, dx: float, dy: float, dz: float,
                               rotation: np.ndarray | None = None) -> np.ndarray:
        """Joint angles (rad) that move the flange by (dx, dy, dz) m from the start pose, and turn
        it by ``rotation`` (a 3 x 3 rotation about the base's axes at the flange: the target is
        ``rotation @ R_start``; None holds the start's orientation).

        One Newton step from the previous reference per 1 ms: the move is about 10 um, and the
        error left after the step is quadratic in it (below 1e-10 m). The Jacobian's inverse is
        refreshed every 4th step (a chord method: what a slightly old inverse leaves, about
        1e-8 m, the next step removes). A jump of more than 0.1 mm iterates to convergence.
        """
        m, d, fid = self.model, self.data_ref, self.fid
        px, py, pz = self._p_start_f
        target_p = self._target
        target_p[0], target_p[1], target_p[2] = px + dx, py + dy, pz + dz  # a tuple would be converted each step
        target_r = self._r_start if rotation is None else rotation @ self._r_start
        q = self.q_ref
        e = self._err
        for i in range(8):
            refresh = self._ik_age >= 4 or i > 0
            if refresh:  # the Jacobian (and the pose with it)
                jac = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)
                pose = d.oMf[fid]  # a copy each time it is read: read it once
            else:  # the pose alone, a third of the cost (the same bits)
                pin.forwardKinematics(m, d, q)
                pose = pin.updateFramePlacement(m, d, fid)
            e[:3] = target_p - pose.translation
            e[3:] = pin.log3(target_r.dot(pose.rotation.T))
            if refresh:
                self._jinv = np.linalg.inv(jac)
                self._ik_age = 0
            self._ik_age += 1
            q = q + self._jinv @ e
            e0, e1, e2, e3, e4, e5 = e.tolist()
            if abs(e0) + abs(e1) + abs(e2) + abs(e3) + abs(e4) + abs(e5) < 1e-4:
                return q
        self._ik_age = 4  # the inverse of a failed solve (NaN, or of a pose never reached) is not kept
        raise LimitViolation(f"{self.name}: no inverse kinematics for an offset of "
                             f"({dx:.4f}, {dy:.4f}, {dz:.4f}) m "
                             f"(residual {np.linalg.norm(e):.1e})")

    def step(self, dt: float, reference: float) -> None:
        self.step_offset(dt, 0.0, 0.0, reference - self.z0)

    def step_offset(self, dt: float, dx: float, dy: float, dz: float, rotation: np.ndarray | None = None) -> None:
        """Track the flange offset (dx, dy, dz) m (and ``rotation``) from the start pose for ``dt`` s."""
        self.step_joints(dt, self.joint_reference_offset(dx, dy, dz, rotation))

    def step_joints(self, dt: float, q_ref: np.ndarray) -> None:
        """Track the joint reference ``q_ref`` (rad) for ``dt`` seconds: the joint limits clip it
        (counted), the velocity limits bound it, the motion model follows it."""
        if not _within(q_ref, self.q_lo, self.q_hi):
            self._violation("position", q_ref)
            q_ref = np.clip(q_ref, self.q_lo, self.q_hi)
        qd_ref = (q_ref - self.q_ref) / dt
        if not _within(qd_ref, self._qd_lo, self.qd_max):
            self._violation("velocity", qd_ref)
            qd_ref = np.clip(qd_ref, self._qd_lo, self.qd_max)
            q_ref = self.q_ref + qd_ref * dt
        # Acceleration estimated over one command period from the reference velocities.
        hist, n = self._qd_hist, len(self._qd_hist)
        self._k += 1
        hist[self._k % n] = qd_ref
        qdd_ref = (qd_ref - hist[(self._k - self.window) % n]) * (1.0 / (self.window * dt))
        r0 = self.q_ref
        self.q_ref = q_ref
        if self.motion_model == "independent":
            # qd_ref = (q_ref - r0)/dt exactly, so its term folds into those of r0 and q_ref:
            # [q; qd] <- C [q; qd; r0; q_ref; qdd_ref], one product for all six joints
            x = self._x
            x[0], x[1], x[2], x[3], x[4] = self.q, self.qd, r0, q_ref, qdd_ref
            self.q, self.qd = self._fold(dt) @ x
        else:
            self.q, self.qd = self._rk4_dynamics(q_ref, qd_ref, qdd_ref, dt)
        # the flange's pose and velocity at the new state (frame velocity in LOCAL_WORLD_ALIGNED)
        m, d, fid = self.model, self.data_act, self.fid
        pin.forwardKinematics(m, d, self.q, self.qd)
        pose = pin.updateFramePlacement(m, d, fid)
        self.flange = pose.translation.copy()
        self.flange_rotation = pose.rotation.copy()
        self._z = float(self.flange[2]) + self.z_offset
        self.flange_velocity = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)  # linear m/s, angular rad/s
        self._v = float(self.flange_velocity.linear[2])

    def _fold(self, dt: float) -> np.ndarray:
        """The independent model's step as one (2, 5) matrix on [q; qd; r0; q_ref; qdd_ref]."""
        if self._folded is None or self._folded[0] != dt:
            (p00, p01, p10, p11), g0, g1, hv, ha = self._coef
            self._folded = (dt, np.array([[p00, p01, g0[0] - hv[0] / dt, g1[0] + hv[0] / dt, ha[0]],
                                          [p10, p11, g0[1] - hv[1] / dt, g1[1] + hv[1] / dt, ha[1]]]))
        return self._folded[1]

    def _torque(self, q, qd, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        m, d = self.model, self.data_act
        if self.motion_model == "pd":
            g = pin.computeGeneralizedGravity(m, d, q)
            # the joint loops compensate gravity_compensation of it; aba adds all of it
            return self.kp * (q_ref - q) + self.kd * (qd_ref - qd) + self.gravity_compensation * g
        qdd_cmd = qdd_ref + self.wn ** 2 * (q_ref - q) + 2.0 * self.zeta * self.wn * (qd_ref - qd)
        return pin.rnea(m, d, q, qd, qdd_cmd)

    def _rk4_dynamics(self, q_ref, qd_ref, qdd_ref, h):
        m, d = self.model, self.data_act

        def f(q, qd, tq):
            # the reference moves linearly over the step (velocity held), as the robot interpolates it
            return pin.aba(m, d, q, qd, self._torque(q, qd, q_ref + (tq - h) * qd_ref, qd_ref, qdd_ref))

        q, qd = self.q, self.qd
        a1 = f(q, qd, 0.0)
        a2 = f(q + 0.5 * h * qd, qd + 0.5 * h * a1, 0.5 * h)
        a3 = f(q + 0.5 * h * (qd + 0.5 * h * a1), qd + 0.5 * h * a2, 0.5 * h)
        a4 = f(q + h * (qd + 0.5 * h * a2), qd + h * a3, h)
        q_new = q + h * qd + h * h / 6.0 * (a1 + a2 + a3)
        qd_new = qd + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        return q_new, qd_new

    def _violation(self, kind: str, values: np.ndarray) -> None:
        if self.limit_violations == 0:
            log.warning("%s: joint %s limit reached (%s); reference clipped", self.name, kind,
                        np.array2string(values, precision=3))
        self.limit_violations += 1


class FlangeIK:
    """Joint offsets (rad) that move an arm's flange by a Cartesian offset, orientation held.

    The PC side of axis corrections (``AK``): the start is the robot's own joint angles at
    RSI_ON (``ASPos`` of the session's first datagram), so the model's pose need not be the
    cell's. Newton's method from the previous solution: one or two iterations per 4 ms cycle.
    """

    def __init__(self, name: str, q0_rad: np.ndarray):
        self.model, self.fid = load_arm(name)
        self.data = self.model.createData()
        self.q0 = np.asarray(q0_rad, dtype=float).copy()
        pin.framesForwardKinematics(self.model, self.data, self.q0)
        pose = self.data.oMf[self.fid]
        self.p0, self.r0 = pose.translation.copy(), pose.rotation.copy()
        self.q = self.q0.copy()
        self._e = np.zeros(6)

    def offset(self, dx: float, dy: float, dz: float, tol_m: float = 1e-9) -> np.ndarray:
        m, d, fid, e = self.model, self.data, self.fid, self._e
        target = self.p0 + (dx, dy, dz)
        q = self.q
        for _ in range(20):
            jac = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)  # also the frames' poses
            pose = d.oMf[fid]
            e[:3] = target - pose.translation
            e[3:] = pin.log3(self.r0 @ pose.rotation.T)
            if np.abs(e).max() < tol_m:
                self.q = q
                return q - self.q0
            q = q + np.linalg.solve(jac + 1e-12 * np.eye(6), e)
        raise LimitViolation(f"no inverse kinematics for a flange offset of ({dx:.4f}, {dy:.4f}, {dz:.4f}) m")
