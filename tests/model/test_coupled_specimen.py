"""A coupled linear specimen over several axes, with the maRTHS benchmark's condensed specimen (its
published K2, C2, M2 over the joint's translation x and rotation, here the robot's x and b)."""

import math

import numpy as np
import pytest

from rthshil.base.config import ConfigError
from rthshil.model.coupled import CoupledSpecimen, CoupledSpecimenSettings

K2 = ((2.3241e6, 8.6123e5), (8.6123e5, 1.0860e6))  # N/m, N/rad; N, N m/rad
C2 = ((390.7, 52.3), (52.3, 92.2))
M2 = ((7.685, 0.0), (0.0, 0.8095))  # kg, kg m^2


def test_the_condensed_joint_couples_translation_and_rotation():
    sp = CoupledSpecimen(CoupledSpecimenSettings(("x", "b"), K2, C2, M2))
    f = sp.step(0.001, np.array([0.004, 0.0]), np.zeros(2))  # 4 mm, no rotation
    assert f[0] == pytest.approx(2.3241e6 * 0.004) and f[1] == pytest.approx(8.6123e5 * 0.004)  # a moment too
    f = sp.step(0.001, np.array([0.004, 0.010]), np.array([0.0, 1.0]))
    assert f[1] == pytest.approx(8.6123e5 * 0.004 + 1.0860e6 * 0.010 + 92.2 * 1.0 + 0.8095 * 1000.0)
    assert f[0] == pytest.approx(2.3241e6 * 0.004 + 8.6123e5 * 0.010 + 52.3 * 1.0)


@pytest.mark.parametrize("fields, why", [
    ({"stiffness": ((1.0, 2.0), (2.0, 4.0))}, "singular"),
    ({"stiffness": ((2.0, 1.0), (0.5, 2.0))}, "not symmetric"),
    ({"stiffness": ((1.0, 0.0), (0.0, -1.0))}, "not positive definite"),
    ({"stiffness": ((1.0,),)}, "2 x 2"),
    ({"stiffness": ((1.0, math.nan), (math.nan, 1.0))}, "not finite"),
    ({"mass": ((1.0, 0.0), (0.0, -0.1))}, "semi-definite"),
    ({"axes": ("x", "x")}, "distinct"), ({"axes": ("x", "q")}, "distinct"),
])
def test_a_specimen_matrix_that_makes_no_sense_is_refused(fields, why):
    base = {"axes": ("x", "b"), "stiffness": K2, "damping": C2, "mass": M2}
    with pytest.raises(ConfigError, match=why):
        CoupledSpecimenSettings(**(base | fields))
