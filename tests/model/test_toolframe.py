"""The six-axis wrench at the interface: the tool's weight removed as the flange turns, the wrench
moved to the tool frame, a tool frame that is not a rotation refused."""

import math

import numpy as np
import pytest

from rthshil.base.config import ConfigError
from rthshil.model.toolframe import ToolFrame


def rot(axis: str, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def test_a_turning_tool_does_not_read_its_own_weight():
    """A 2 kg tool whose centre of mass is 0.1 m out along the sensor's z, tared at the start; the
    flange turns through 60 deg about two axes while the specimen pushes with a known wrench."""
    tool = ToolFrame(tool_mass_kg=2.0, tool_com_m=(0.0, 0.0, 0.1))
    r0 = rot("x", 180.0)  # the sensor looking down, as on a KR16's flange at its start pose
    specimen = np.array([1.0, -2.0, 30.0, 0.5, 0.2, -0.1])  # in the sensor's axes
    worst_raw = 0.0
    for r in (r0, r0 @ rot("y", 30.0), r0 @ rot("x", 45.0) @ rot("y", -60.0), r0 @ rot("z", 90.0)):
        reading = specimen + tool.weight_wrench(r) - tool.weight_wrench(r0)  # tared at r0
        worst_raw = max(worst_raw, float(np.max(np.abs(reading - specimen))))
        np.testing.assert_allclose(tool.interface_wrench(reading, r, r0), specimen, atol=1e-12)
    assert worst_raw > 10.0  # without the compensation the weight would read as a specimen force


def test_the_wrench_moves_to_the_tool_frame_about_its_origin():
    """The sensor turned 90 deg about z in the tool and 0.05 m above its origin: a force along the
    sensor's x is one along the tool's y, with a moment about the tool's origin."""
    tool = ToolFrame(sensor_rotation=tuple(map(tuple, rot("z", 90.0))), sensor_offset_m=(0.0, 0.0, 0.05))
    w = tool.interface_wrench(np.array([10.0, 0, 0, 0, 0, 0]), np.eye(3), np.eye(3))
    np.testing.assert_allclose(w, [0.0, 10.0, 0.0, -0.5, 0.0, 0.0], atol=1e-12)  # (0, 0, .05) x (0, 10, 0)
    assert ToolFrame.components(w, ("y", "c")).tolist() == pytest.approx([10.0, -0.5])


@pytest.mark.parametrize("fields, why", [
    ({"sensor_rotation": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 2.0))}, "not a rotation"),
    ({"sensor_rotation": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0))}, "not a rotation"),  # a mirror
    ({"sensor_rotation": ((1.0, 0.0), (0.0, 1.0))}, "3 x 3"),
    ({"tool_mass_kg": -1.0}, "tool_mass_kg"), ({"tool_com_m": (0.0, math.nan, 0.0)}, "tool_com_m"),
])
def test_a_tool_frame_that_makes_no_sense_is_refused(fields, why):
    with pytest.raises(ConfigError, match=why):
        ToolFrame(**fields)


def test_an_axis_that_is_not_one_is_refused():
    with pytest.raises(ConfigError, match="no interface axis"):
        ToolFrame.components(np.zeros(6), ("q",))
