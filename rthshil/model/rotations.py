"""KUKA's A, B, C angles and rotation matrices (pure).

KUKA spells an orientation as Z-Y-X Euler angles: a turn A about Z, then B about the new Y, then
C about the new X (``R = Rz(A) Ry(B) Rx(C)``); RSI's RIst, RSol and RKorr carry them in degrees.
"""

from __future__ import annotations

import math

import numpy as np


def abc_rotation(a: float, b: float, c: float) -> np.ndarray:
    """The rotation of KUKA angles A, B, C (rad): about Z by A, then Y by B, then X by C (Z-Y-X)."""
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    return np.array([[ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
                     [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
                     [-sb, cb * sc, cb * cc]])


def kuka_abc_deg(rotation: np.ndarray) -> tuple[float, float, float]:
    """KUKA A, B, C (deg): Z-Y-X Euler angles of a rotation matrix."""
    r = rotation
    b = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(math.cos(b)) > 1e-9:
        a = math.atan2(r[1, 0], r[0, 0])
        c = math.atan2(r[2, 1], r[2, 2])
    else:  # gimbal lock: put everything in A
        a, c = math.atan2(-r[0, 1], r[1, 1]), 0.0
    return math.degrees(a), math.degrees(b), math.degrees(c)


__all__ = ["abc_rotation", "kuka_abc_deg"]
