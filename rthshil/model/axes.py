"""The interface's axes (pure): names, order and units.

A robot's flange has six: the translations ``x``, ``y``, ``z`` (m inside, mm at the RSI boundary)
and the rotations ``a``, ``b``, ``c`` about them (rad inside, degrees at the boundary; KUKA's A,
B, C about the Base's z, y and x, small corrections about the tool frame's axes). A multi-axis
scenario names the axes its interface uses, in this order; the one-axis experiments use ``z``.
"""

from __future__ import annotations

import math
from typing import Sequence

from ..base.config import ConfigError

AXES = ("x", "y", "z", "a", "b", "c")
ROTATIONS = ("a", "b", "c")
# the RSI boundary: a translation in mm per m, a rotation in degrees per rad
TO_BOUNDARY = {axis: (1e3 if axis not in ROTATIONS else 180.0 / math.pi) for axis in AXES}


def checked_axes(axes: Sequence[str], where: str = "axes") -> tuple[str, ...]:
    """The axes in the flange's order (x, y, z, a, b, c); an unknown, repeated or empty list is
    a :class:`ConfigError`."""
    names = tuple(str(a).lower() for a in axes)
    unknown = [a for a in names if a not in AXES]
    if unknown:
        raise ConfigError(f"{where}: '{unknown[0]}' is not an axis (one of {', '.join(AXES)})")
    if len(set(names)) != len(names):
        raise ConfigError(f"{where}: an axis is named twice in {list(names)}")
    if not names:
        raise ConfigError(f"{where}: name at least one axis")
    return tuple(a for a in AXES if a in names)


def is_rotation(axis: str) -> bool:
    return axis in ROTATIONS


def unit(axis: str) -> str:
    """The SI unit of a position on this axis."""
    return "rad" if is_rotation(axis) else "m"
