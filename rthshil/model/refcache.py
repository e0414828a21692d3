"""The reference solution, computed once per scenario and kept on disk.

:func:`cached_reference` keys a :func:`~rthshil.reference.reference_solution` by everything it
depends on: the scenario's every field, the bytes of its matrix files (for
``[numerical.matrices_files]``), the solver method and tolerances, and the cache format. The
arrays go to ``$RTHSHIL_CACHE_DIR`` (default ``$XDG_CACHE_HOME/rthshil/reference``, else
``~/.cache/rthshil/reference``) as ``.npz`` (no pickles). A file that is unreadable, of other
arrays or of another key is recomputed and replaced; a cache folder that cannot be written is
skipped (the reference is then just computed). ``RTHSHIL_CACHE_DIR=off`` switches it off.

:func:`cached_multi_axis_reference` does the same for a multi-axis scenario's reference (its
LSODA or Newmark solve is 1 to 4 s of CPU at every start of a multi-axis run otherwise).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, TypeVar

import numpy as np

from ..base.config import to_mapping
from .reference import ReferenceSolution, reference_solution
from .scenario import Scenario

if TYPE_CHECKING:  # imported when a multi-axis reference is asked for: a one-axis run needs none of them
    from .multireference import MultiAxisReference
    from .multiscenario import MultiAxisScenario

FORMAT = 1
FIELDS = ("t", "z", "zdot", "y", "force")
MULTI_FIELDS = ("t", "z", "force", "axes")
R = TypeVar("R")


def cache_dir() -> Path | None:
    env = os.environ.get("RTHSHIL_CACHE_DIR")
    if env == "off":
        return None
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "rthshil" / "reference"


def reference_key(scenario: Scenario, method: str, rtol: float, atol: float) -> str:
    doc = {"format": FORMAT, "scenario": to_mapping(scenario), "method": method, "rtol": rtol, "atol": atol}
    doc["scenario"].pop("name", None)  # the name changes nothing
    doc["scenario"].pop("transfer", None)  # nor does the transfer system: the reference has none
    doc["scenario"].pop("touch_off", None)  # nor a calibration of the lab
    files = scenario.numerical.matrices_files
    names = ("mass", "damping", "stiffness", "base_stiffness", "base_damping", "constant_force")
    return _key(doc, [getattr(files, name) for name in names] if files is not None else [])


def _key(doc: dict, files: list[str]) -> str:
    """The hash of ``doc`` and of the bytes of ``files`` (a file that cannot be read by its name)."""
    h = hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode())
    for path in files:
        try:
            h.update(Path(path).read_bytes())
        except OSError:
            h.update(b"missing:" + path.encode())
    return h.hexdigest()[:32]


def cached_reference(scenario: Scenario, method: str = "LSODA", rtol: float = 1e-8,
                     atol: float = 1e-10) -> ReferenceSolution:
    return _cached(reference_key(scenario, method, rtol, atol), FIELDS,
                   lambda: reference_solution(scenario, method=method, rtol=rtol, atol=atol),
                   lambda data: ReferenceSolution(*(np.array(data[f]) for f in FIELDS)))


def multi_axis_reference_key(scenario: MultiAxisScenario, cycles: int | None = None) -> str:
    """The key of a multi-axis reference: the scenario's fields the reference reads (all but its
    name, transfer system and controllers), the cycles asked for, and the bytes of the data files
    its model reads (the ground-motion record, the maRTHS frame's matrices)."""
    from .groundmotion import record_path
    from .marths import DATA as MARTHS_DATA

    doc = {"format": FORMAT, "kind": "multi-axis", "scenario": to_mapping(scenario), "cycles": cycles}
    for name in ("name", "transfer", "ilc", "ilc_coupling", "npc", "axis", "compensator", "kp"):
        doc["scenario"].pop(name, None)  # none of them changes the monolithic model's motion
    files: list[Path] = []
    if scenario.excitation.kind == "ground":
        files.append(record_path(scenario.excitation.record))
    if scenario.numerical.model == "frame":
        files += [MARTHS_DATA / "K_matrix.csv", MARTHS_DATA / "M_matrix.csv"]
    return _key(doc, [str(path) for path in files])


def cached_multi_axis_reference(scenario: MultiAxisScenario, cycles: int | None = None) -> MultiAxisReference:
    """:func:`~rthshil.model.multireference.multi_axis_reference`, computed once and kept on disk
    as the one-axis reference is (same folder, same rules)."""
    from . import multireference

    def read(data: Any) -> MultiAxisReference:
        return multireference.MultiAxisReference(np.array(data["t"]), np.array(data["z"]), np.array(data["force"]),
                                                 tuple(str(a) for a in data["axes"]))

    return _cached(multi_axis_reference_key(scenario, cycles), MULTI_FIELDS,
                   lambda: multireference.multi_axis_reference(scenario, cycles), read)


def _cached(key: str, fields: tuple[str, ...], compute: Callable[[], R], load: Callable[[Any], R]) -> R:
    """The arrays kept under ``key`` (``load`` builds the result from them), else ``compute()``
    and keep its ``fields``: a file unreadable, cut short or of another key is computed again."""
    folder = cache_dir()
    path = folder / f"{key}.npz" if folder is not None else None
    if path is not None and path.exists():
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["key"]) == key and all(f in data for f in fields):
                    return load(data)
        except (OSError, ValueError, KeyError, EOFError):
            pass  # unreadable or cut short: computed again below
    ref = compute()
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
            np.savez(tmp, key=np.array(key), **{f: np.asarray(getattr(ref, f)) for f in fields})
            os.replace(tmp, path)  # whole or not at all, also with parallel sweeps
        except OSError:
            pass
    return ref


def reference_at_command_period(scenario: Scenario) -> tuple[np.ndarray, np.ndarray] | None:
    """The trial's reference z_ref (m), F_ref (N) at the command period (what the monitor draws),
    or None if the reference cannot be computed for this scenario."""
    try:
        ref = cached_reference(scenario)
    except Exception:  # a scenario the reference cannot integrate (OpenSees): the page just has none
        return None
    every = scenario.solver.command_every
    return ref.z[::every], ref.force[::every]
