"""Large numerical substructures: matrices in files, read and written.

:func:`load_matrix_files` reads a :class:`~rthshil.model.scenario.MatrixFiles` set (``.npy`` dense,
``.mtx`` Matrix Market and ``.npz`` ``scipy.sparse`` kept sparse) into a
:class:`~rthshil.model.linear.LinearModel`, checking shapes, finiteness and a positive mass.
:func:`write_model` writes a model as a scenario TOML plus Matrix Market / ``.npy`` files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.sparse as sparse

from ..base.config import ConfigError
from .linear import LinearModel
from .scenario import MatrixFiles

MATRICES = ("mass", "damping", "stiffness")
VECTORS = ("base_stiffness", "base_damping", "constant_force")


def _read(path: str, what: str):
    p = Path(path)
    try:
        if p.suffix == ".npy":
            return np.load(p, allow_pickle=False)
        if p.suffix == ".mtx":
            from scipy.io import mmread

            return mmread(str(p))
        if p.suffix == ".npz":
            return sparse.load_npz(p)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"numerical.matrices_files.{what}: cannot read {p} ({exc})") from None
    raise ConfigError(f"numerical.matrices_files.{what}: {p.name} is not .npy, .mtx or .npz")


def load_matrix_files(files: MatrixFiles) -> LinearModel:
    mats = {}
    for name in MATRICES:
        m = _read(getattr(files, name), name)
        m = sparse.csr_matrix(m, dtype=float) if sparse.issparse(m) else np.asarray(m, dtype=float)
        mats[name] = m
    n = mats["stiffness"].shape[0]
    for name, m in mats.items():
        if m.shape != (n, n):
            raise ConfigError(f"numerical.matrices_files.{name}: {m.shape[0]} x {m.shape[1]}, the stiffness is "
                              f"{n} x {n}")
        data = m.data if sparse.issparse(m) else m
        if not np.all(np.isfinite(data)):
            raise ConfigError(f"numerical.matrices_files.{name}: entries that are not finite")
    vecs = {}
    for name in VECTORS:
        v = _read(getattr(files, name), name)
        v = np.asarray(v.toarray() if sparse.issparse(v) else v, dtype=float).ravel()
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise ConfigError(f"numerical.matrices_files.{name}: must be {n} finite entries, got {v.size}")
        vecs[name] = v
    if not 0 <= files.interface_dof < n:
        raise ConfigError(f"numerical.matrices_files.interface_dof must be in 0..{n - 1}")
    mass = mats["mass"]
    diag = mass.diagonal() if sparse.issparse(mass) else np.diag(mass)
    if np.any(diag <= 0):
        raise ConfigError("numerical.matrices_files.mass: every diagonal entry must be positive")
    return LinearModel(mass, mats["damping"], mats["stiffness"], vecs["base_stiffness"], vecs["base_damping"],
                       vecs["constant_force"], files.interface_dof)


def write_model(model: LinearModel, folder: str | Path, name: str, base_scenario: str = "kist-table1") -> Path:
    """Write ``model`` into ``folder`` (Matrix Market matrices, ``.npy`` vectors) and a scenario
    TOML using it, the rest of the scenario from ``base_scenario``; returns the TOML's path."""
    from scipy.io import mmwrite

    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    for mat in MATRICES:
        mmwrite(str(d / f"{mat}.mtx"), sparse.csr_matrix(getattr(model, mat)), precision=17)
    for vec in VECTORS:
        np.save(d / f"{vec}.npy", np.asarray(getattr(model, vec), dtype=float))
    table = {**{m: f"{m}.mtx" for m in MATRICES}, **{v: f"{v}.npy" for v in VECTORS},
             "interface_dof": model.interface_dof}
    return write_scenario(d, name, base_scenario, "matrices_files", table)


def write_scenario(folder: Path, name: str, base_scenario: str, kind: str, table: dict) -> Path:
    """``folder/name.toml``: ``base_scenario`` with its numerical substructure replaced by the
    ``[numerical.<kind>]`` table (``matrices_files`` or ``opensees``); returns its path."""
    from ..base.config import to_mapping
    from .overrides import dump_toml
    from .scenario import load_scenario

    data = to_mapping(load_scenario(base_scenario))
    data["name"] = name
    num = data["numerical"]
    for other in ("matrices", "matrices_files", "opensees"):
        num.pop(other, None)
    num[kind] = table
    path = Path(folder) / f"{name}.toml"
    path.write_text(f"# {name}: written by rthshil model\n" + dump_toml(data))
    return path
