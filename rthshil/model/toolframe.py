"""The six-axis wrench at the interface: the sensor's wrench moved to the tool frame, the tool's
own weight removed as the flange turns (pure).

A lab mounts the force/torque sensor on the flange and the tool (the fixture that holds the
specimen) on the sensor. What the sensor reads is the specimen's wrench *plus* the tool's weight,
whose components in the sensor's axes change as the flange turns: a tool that tilts must not read
its own weight as a specimen force. :class:`ToolFrame` (``[tool]`` of a scenario) holds

* ``sensor_rotation``: the sensor's axes in the tool frame (a 3 x 3 rotation, rows the tool's axes:
  ``v_tool = R v_sensor``), and ``sensor_offset_m``, the sensor's origin in the tool frame, so that
  the moment is taken about the tool's origin (the interface point);
* ``tool_mass_kg`` and ``tool_com_m`` (the tool's centre of mass in the sensor's axes).

The sensor is tared at one orientation of the flange (:meth:`ToolFrame.interface_wrench`'s
``rotation_at_tare``); the tool's weight then reads zero there, and as the flange turns the
difference of its weight's wrench between now and the tare is removed. The interface axes are
``x, y, z`` (forces along the tool's axes) and ``a, b, c`` (moments about its z, y and x: KUKA's
A, B, C order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..base.config import ConfigError

IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
AXIS_COMPONENT = {"x": 0, "y": 1, "z": 2, "a": 5, "b": 4, "c": 3}  # wrench (Fx Fy Fz Mx My Mz) index per axis


def _vector(name: str, v) -> None:
    if len(v) != 3 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in v):
        raise ConfigError(f"'tool.{name}' must be three finite numbers, got {list(v)!r}")


@dataclass(frozen=True)
class ToolFrame:
    """``[tool]``: the sensor-to-tool transform and the tool's mass (SI: m, kg; rotations unitless)."""

    sensor_rotation: tuple[tuple[float, ...], ...] = IDENTITY
    sensor_offset_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    tool_mass_kg: float = 0.0
    tool_com_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    g: float = 9.81

    def __post_init__(self) -> None:
        r = np.asarray(self.sensor_rotation, dtype=float)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise ConfigError(f"'tool.sensor_rotation' must be a 3 x 3 matrix, got {self.sensor_rotation!r}")
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or not abs(np.linalg.det(r) - 1.0) < 1e-6:
            raise ConfigError("'tool.sensor_rotation' is not a rotation (orthonormal, determinant +1): "
                              f"R R^T - I has {np.max(np.abs(r @ r.T - np.eye(3))):.2g} at most, det {np.linalg.det(r):.6g}")
        _vector("sensor_offset_m", self.sensor_offset_m)
        _vector("tool_com_m", self.tool_com_m)
        if not (math.isfinite(self.tool_mass_kg) and self.tool_mass_kg >= 0):
            raise ConfigError(f"'tool.tool_mass_kg' must be zero or positive, got {self.tool_mass_kg!r}")

    @property
    def rotation(self) -> np.ndarray:
        return np.asarray(self.sensor_rotation, dtype=float)

    def weight_wrench(self, sensor_in_base: np.ndarray) -> np.ndarray:
        """The tool's weight as the sensor reads it (N, N m in the sensor's axes), the sensor's
        orientation in the base frame ``sensor_in_base`` (3 x 3, ``v_base = R v_sensor``)."""
        f = np.asarray(sensor_in_base, dtype=float).T @ np.array([0.0, 0.0, -self.tool_mass_kg * self.g])
        return np.concatenate([f, np.cross(np.asarray(self.tool_com_m, dtype=float), f)])

    @cached_property
    def to_tool(self) -> np.ndarray:
        """The 6 x 6 move of a sensor wrench to the tool frame: ``f = R f_s``, ``m = R m_s + p x f``
        (``p`` the sensor's origin in the tool frame)."""
        r = self.rotation
        px, py, pz = self.sensor_offset_m
        skew = np.array([[0.0, -pz, py], [pz, 0.0, -px], [-py, px, 0.0]])
        out = np.zeros((6, 6))
        out[:3, :3] = out[3:, 3:] = r
        out[3:, :3] = skew @ r
        return out

    def affine(self, sensor_in_base: np.ndarray, rotation_at_tare: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``A``, ``c`` with :meth:`interface_wrench` ``= A w + c`` at this orientation and tare (the
        tool's weight change is the constant): worked out once per orientation, applied per sample."""
        a = self.to_tool
        return a, -(a @ (self.weight_wrench(sensor_in_base) - self.weight_wrench(rotation_at_tare)))

    def interface_wrench(self, sensor_wrench: np.ndarray, sensor_in_base: np.ndarray,
                         rotation_at_tare: np.ndarray) -> np.ndarray:
        """The specimen's wrench at the interface, in the tool's axes about its origin: the reading
        less the change of the tool's weight since the tare, moved to the tool frame."""
        a, c = self.affine(sensor_in_base, rotation_at_tare)
        return a @ np.asarray(sensor_wrench, dtype=float) + c

    @staticmethod
    def components(wrench_tool: np.ndarray, axes: tuple[str, ...]) -> np.ndarray:
        """The interface axes' components of a tool-frame wrench (forces for x y z, moments for a b c)."""
        try:
            return np.array([wrench_tool[AXIS_COMPONENT[a]] for a in axes])
        except KeyError as exc:
            raise ConfigError(f"no interface axis {exc.args[0]!r} (axes are x, y, z, a, b, c)") from None


__all__ = ["AXIS_COMPONENT", "ToolFrame"]
