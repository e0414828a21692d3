"""A linear n-DOF numerical substructure as matrices (dense, or sparse for large structured models).

``M x'' + C x' + K x = kb zex + cb zex' + f0 - e_i F'ad`` (SI units, heights in m); see
:mod:`rthshil.substructure` for how it is stepped.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace

import numpy as np

# A model of at least this many DOF whose stiffness is at most this dense, with a diagonal
# mass, is stepped through sparse matrices (chains, shear buildings).
SPARSE_MIN_DOF = 32
SPARSE_MAX_DENSITY = 0.1


def issparse(m) -> bool:
    """``scipy.sparse.issparse`` without loading scipy.sparse (0.2 s): before it is loaded,
    nothing can be sparse."""
    module = sys.modules.get("scipy.sparse")
    return module is not None and module.issparse(m)


@dataclass(frozen=True)
class LinearModel:
    """Matrices of the numerical substructure (SI units)."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    base_stiffness: np.ndarray
    base_damping: np.ndarray
    constant_force: np.ndarray
    interface_dof: int

    @property
    def n(self) -> int:
        return self.mass.shape[0]

    @property
    def is_sparse(self) -> bool:
        return issparse(self.stiffness)

    def _solve(self, rhs: np.ndarray) -> np.ndarray:
        if self.is_sparse:
            from scipy import sparse
            from scipy.sparse.linalg import spsolve

            return np.asarray(spsolve(sparse.csc_matrix(self.stiffness), rhs))
        return np.linalg.solve(self.stiffness, rhs)

    @property
    def selector(self) -> np.ndarray:
        e = np.zeros(self.n)
        e[self.interface_dof] = 1.0
        return e

    def static_displacement(self, zex: float, interface_force: float) -> np.ndarray:
        """Heights (m) in static equilibrium for base height ``zex`` and a constant force."""
        rhs = self.base_stiffness * zex + self.constant_force - self.selector * interface_force
        return self._solve(rhs)

    def base_height_for(self, z_interface: float, interface_force: float) -> float:
        """The base height whose static equilibrium puts the interface at ``z_interface``."""
        unit = self._solve(np.asarray(self.base_stiffness, dtype=float))[self.interface_dof]
        if abs(unit) < 1e-12:
            raise ValueError("the base does not move the interface statically (K^-1 kb = 0 there)")
        offset = self.static_displacement(0.0, interface_force)[self.interface_dof]
        return (z_interface - offset) / unit

    def state_space(self):
        """``s = [x, x']``; prescribed input ``p = [zex, zex']``; held input ``u = [1, F'ad]``.
        ``A`` is sparse (CSR) for a sparse model, dense otherwise; ``Bp``, ``Bh`` are dense."""
        n = self.n
        if self.is_sparse:
            from scipy import sparse

            minv = sparse.diags(1.0 / self.mass.diagonal())
            a = sparse.bmat([[None, sparse.identity(n)], [-(minv @ self.stiffness), -(minv @ self.damping)]],
                            format="csr")
            minv_vec = 1.0 / self.mass.diagonal()
            bp = np.zeros((2 * n, 2))
            bp[n:, 0] = minv_vec * self.base_stiffness
            bp[n:, 1] = minv_vec * self.base_damping
            bh = np.zeros((2 * n, 2))
            bh[n:, 0] = minv_vec * self.constant_force
            bh[n:, 1] = -minv_vec * self.selector
            return a, bp, bh
        minv = np.linalg.inv(self.mass)
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -minv @ self.stiffness
        a[n:, n:] = -minv @ self.damping
        bp = np.zeros((2 * n, 2))
        bp[n:, 0] = minv @ self.base_stiffness
        bp[n:, 1] = minv @ self.base_damping
        bh = np.zeros((2 * n, 2))
        bh[n:, 0] = minv @ self.constant_force
        bh[n:, 1] = -minv @ self.selector
        return a, bp, bh


def as_sparse_if_structured(model: LinearModel) -> LinearModel:
    """The model with sparse (CSR) matrices when that is cheaper to step: at least
    :data:`SPARSE_MIN_DOF` DOF, a diagonal mass, a stiffness at most :data:`SPARSE_MAX_DENSITY`
    dense. Otherwise dense arrays. Same values either way."""
    n = model.n
    dense = {name: (getattr(model, name).toarray() if issparse(getattr(model, name))
                    else np.asarray(getattr(model, name), dtype=float)) for name in ("mass", "damping", "stiffness")}
    nnz = np.count_nonzero(dense["stiffness"]) if not issparse(model.stiffness) else model.stiffness.nnz
    diagonal_mass = np.count_nonzero(dense["mass"] - np.diag(np.diag(dense["mass"]))) == 0
    if n >= SPARSE_MIN_DOF and diagonal_mass and nnz <= SPARSE_MAX_DENSITY * n * n:
        from scipy import sparse

        return replace(model, **{k: sparse.csr_matrix(getattr(model, k)) for k in ("mass", "damping", "stiffness")})
    return replace(model, **dense)
