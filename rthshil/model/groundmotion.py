"""Ground-acceleration records (pure): a file of two columns, time (s) and acceleration (m/s²).

The RTHS benchmark control problem's three records ship with the project
(``rthshil/model/groundmotions/``, their sources in ``SOURCES.md``); any other record file in
the same format can be named by its path. Between samples the acceleration is linear in time;
before the first and after the last sample it is zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base.config import ConfigError

RECORDS_DIR = Path(__file__).parent / "groundmotions"
BUILT_IN = ("elcentro", "kobe", "morganhill")


@dataclass(frozen=True)
class GroundMotion:
    """A record: ``t_s`` strictly increasing, ``acc_m_s2`` finite, scaled by ``scale``."""

    name: str
    t_s: np.ndarray
    acc_m_s2: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def pga_m_s2(self) -> float:
        return float(np.max(np.abs(self.acc_m_s2)))

    def scaled(self, factor: float) -> GroundMotion:
        if not (math.isfinite(factor) and factor > 0):
            raise ConfigError(f"a record's intensity must be a positive number, got {factor!r}")
        return GroundMotion(self.name, self.t_s, self.acc_m_s2 * factor)

    def at(self, t: np.ndarray) -> np.ndarray:
        """The acceleration at the times ``t`` (linear between samples, zero outside)."""
        return np.interp(t, self.t_s, self.acc_m_s2, left=0.0, right=0.0)


def record_path(name_or_path: str) -> Path:
    """The file of a built-in record's name, or the path given."""
    return RECORDS_DIR / f"{name_or_path}.csv" if name_or_path in BUILT_IN else Path(name_or_path)


def load_ground_motion(name_or_path: str) -> GroundMotion:
    """A built-in record by name (``elcentro``, ``kobe``, ``morganhill``) or a CSV/whitespace file
    of two columns (a header line is skipped). Refused: a missing file, fewer than two samples,
    a time that does not increase, a value that is not finite."""
    path = record_path(name_or_path)
    if not path.exists():
        raise ConfigError(f"ground motion {name_or_path!r}: not one of {', '.join(BUILT_IN)} and no such file")
    if path.is_dir():
        raise ConfigError(f"ground motion {path}: is a folder, not a record file")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"ground motion {path}: cannot be read ({exc})") from None
    rows = []
    for i, line in enumerate(text.splitlines(), 1):
        parts = line.replace(",", " ").split()
        if not parts or line.lstrip().startswith("#"):
            continue
        try:
            values = [float(p) for p in parts]
        except ValueError:
            if not rows:
                continue  # a header
            raise ConfigError(f"ground motion {path}, line {i}: not two numbers: {line.strip()!r}") from None
        if len(values) != 2:
            raise ConfigError(f"ground motion {path}, line {i}: {len(values)} columns, want time and acceleration")
        rows.append(values)
    if len(rows) < 2:
        raise ConfigError(f"ground motion {path}: fewer than two samples")
    data = np.asarray(rows)
    if not np.all(np.isfinite(data)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
        raise ConfigError(f"ground motion {path}: sample {bad + 1} is not finite ({data[bad].tolist()})")
    dt = np.diff(data[:, 0])
    if not np.all(dt > 0):
        bad = int(np.flatnonzero(dt <= 0)[0])
        raise ConfigError(f"ground motion {path}: time does not increase at sample {bad + 2} "
                          f"({data[bad, 0]:g} s, then {data[bad + 1, 0]:g} s)")
    return GroundMotion(path.stem, data[:, 0].copy(), data[:, 1].copy())
