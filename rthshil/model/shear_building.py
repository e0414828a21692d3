"""A shear building, the model RTHS labs couple most: a chain of storeys hung from the moving base.

:func:`shear_building` hangs it as the paper's mass is: storey 1 on a storey spring k and
dashpot c below the base, storey i below storey i-1, the interface the last storey (which meets
the specimen below it). Heights are absolute; every spring has rest length ``storey_height_m``,
so ``constant_force`` holds gravity and the rest lengths. With n = 1 and the defaults it is the
paper's 1-DOF substructure. Stiffness and damping are tridiagonal, the mass diagonal: the core
steps it through sparse, banded matrices. ``rthshil model shear-building`` writes it with
:func:`rthshil.model.matrix_files.write_model`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse

from ..base.config import ConfigError
from .linear import LinearModel


def shear_building(n: int, storey_mass_kg: float = 9.6187, storey_stiffness_n_per_m: float = 10_000.0,
                   storey_damping_n_s_per_m: float = 500.0, storey_height_m: float = 0.2,
                   g: float = 9.81) -> LinearModel:
    """An n-storey shear building hung from the moving base (see the module), the interface
    its last storey."""
    if n < 1:
        raise ConfigError(f"a shear building needs at least 1 storey, got {n}")
    for name, v in (("storey mass", storey_mass_kg), ("storey stiffness", storey_stiffness_n_per_m),
                    ("storey height", storey_height_m)):
        if not v > 0:
            raise ConfigError(f"the {name} must be positive, got {v}")
    if not storey_damping_n_s_per_m >= 0:
        raise ConfigError(f"the storey damping must be zero or more, got {storey_damping_n_s_per_m}")

    def chain(k: float) -> sparse.csr_matrix:
        main = np.full(n, 2.0 * k)
        main[-1] = k  # the top storey has no spring above it
        off = np.full(n - 1, -k)
        return sparse.diags([off, main, off], [-1, 0, 1], format="csr")

    k, c, m, L = storey_stiffness_n_per_m, storey_damping_n_s_per_m, storey_mass_kg, storey_height_m
    kb, cb = np.zeros(n), np.zeros(n)
    kb[0], cb[0] = k, c
    # the spring above storey i: -k (x_i - x_(i-1) + L) on it; the one below: +k (x_(i+1) - x_i + L)
    f0 = np.full(n, -m * g - k * L)
    f0[:-1] += k * L
    return LinearModel(sparse.diags(np.full(n, m), format="csr"), chain(c), chain(k), kb, cb, f0, n - 1)
