"""A coupled linear specimen over several interface axes: ``F = K x + C x' + M x''`` (pure).

The specimen of a multi-axial test (a frame joint driven in translation and rotation together,
the maRTHS benchmark's condensed column-and-beam) couples its axes: a translation makes a moment,
a rotation a force. :class:`CoupledSpecimenSettings` holds its stiffness, damping and mass over
the axes (``x, y, z`` in m and N, ``a, b, c`` in rad and N m), checked when loaded: square and of
the axes' size, finite, symmetric, the stiffness positive definite (a singular one has a
mechanism no test can impose), damping and mass positive semi-definite. :class:`CoupledSpecimen`
is driven by the axes' motion from where it started and returns the axes' forces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.config import ConfigError
from .toolframe import AXIS_COMPONENT

Matrix = tuple[tuple[float, ...], ...]


def checked_matrix(name: str, m: Matrix, n: int, definite: bool) -> np.ndarray:
    """``m`` as an n x n array, or a :class:`ConfigError` naming ``name`` (a full key): not square,
    not finite, not symmetric, not positive (semi-)definite."""
    a = np.asarray(m, dtype=float)
    if a.shape != (n, n):
        raise ConfigError(f"'{name}' must be {n} x {n} (one row and column per axis), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"'{name}' has a value that is not finite")
    scale = max(float(np.max(np.abs(a))), 1e-300)
    if not np.allclose(a, a.T, rtol=1e-9, atol=1e-12 * scale):
        i, j = np.unravel_index(int(np.argmax(np.abs(a - a.T))), a.shape)
        raise ConfigError(f"'{name}' is not symmetric: [{i}][{j}] = {a[i, j]:g}, [{j}][{i}] = {a[j, i]:g}")
    eig = np.linalg.eigvalsh(a)
    if definite and eig.min() <= 1e-12 * scale:
        raise ConfigError(f"'{name}' is singular or not positive definite (smallest eigenvalue "
                          f"{eig.min():.3g}): the specimen would have a mechanism")
    if not definite and eig.min() < -1e-9 * scale:
        raise ConfigError(f"'{name}' is not positive semi-definite (eigenvalue {eig.min():.3g})")
    return a


@dataclass(frozen=True)
class CoupledSpecimenSettings:
    axes: tuple[str, ...]
    stiffness: Matrix
    damping: Matrix | None = None  # zero
    mass: Matrix | None = None  # zero

    def __post_init__(self) -> None:
        if not self.axes or len(set(self.axes)) != len(self.axes) or any(a not in AXIS_COMPONENT for a in self.axes):
            raise ConfigError(f"'specimen.axes' must be distinct axes of x, y, z, a, b, c, got {list(self.axes)!r}")
        n = len(self.axes)
        checked_matrix("specimen.stiffness", self.stiffness, n, True)
        if self.damping is not None:
            checked_matrix("specimen.damping", self.damping, n, False)
        if self.mass is not None:
            checked_matrix("specimen.mass", self.mass, n, False)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = len(self.axes)
        z = np.zeros((n, n))
        return (np.asarray(self.stiffness, dtype=float),
                z if self.damping is None else np.asarray(self.damping, dtype=float),
                z if self.mass is None else np.asarray(self.mass, dtype=float))


class CoupledSpecimen:
    """Driven by the axes' positions (from where it started) and velocities; the axes' forces."""

    def __init__(self, settings: CoupledSpecimenSettings):
        self.axes = settings.axes
        self.k, self.c, self.m = settings.matrices()
        self.reset()

    def reset(self) -> None:
        n = len(self.axes)
        self.x = np.zeros(n)
        self.v = np.zeros(n)
        self.f = np.zeros(n)

    def step(self, dt: float, x1: np.ndarray, v1: np.ndarray) -> np.ndarray:
        """Advance ``dt`` (s) to positions ``x1`` and velocities ``v1``; the forces there (the
        acceleration is the velocities' change over the step)."""
        x1, v1 = np.asarray(x1, dtype=float), np.asarray(v1, dtype=float)
        a = (v1 - self.v) / dt
        self.x, self.v = x1, v1
        self.f = self.k @ x1 + self.c @ v1 + self.m @ a
        return self.f


__all__ = ["CoupledSpecimen", "CoupledSpecimenSettings"]
