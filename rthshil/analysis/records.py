"""Nonlinearity of a recorded signal: a CSV column (a server record, a test's data) scored.

:func:`score_csv` reads the columns, drops the rows where they are not finite (outside a trial a
server record's physics columns are NaN), scores them (:func:`~rthshil.analysis.nonlinearity.score`)
and adds the classic baselines: the AR(5) residual ratio against a reference record, and the
coherence deficit between input and signal.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..base.config import ConfigError
from . import baselines
from .nonlinearity import Score, Settings, score


def read_columns(path: str | Path, names: list[str]) -> dict[str, np.ndarray]:
    """The named columns of a CSV file as float arrays; a clear error for a missing column or a
    value that is not a number."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if not rows:
        raise ConfigError(f"{path}: no rows")
    out = {}
    for name in names:
        if name not in rows[0]:
            raise ConfigError(f"{path}: no column '{name}' (columns: {', '.join(rows[0])})")
        try:
            out[name] = np.array([float(r[name]) for r in rows])
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{path}: column '{name}' holds a value that is not a number ({exc})") from exc
    return out


def score_csv(path: str | Path, signal: str, input_: str | None, settings: Settings,
              reference: str | Path | None = None) -> tuple[dict, Score]:
    """The report of one CSV column (and the score, for its histograms)."""
    cols = read_columns(path, [signal] + ([input_] if input_ else []))
    y = cols[signal]
    u = cols[input_] if input_ else None
    keep = np.isfinite(y) & (np.isfinite(u) if u is not None else True)
    y, u = y[keep], (u[keep] if u is not None else None)
    try:
        sc = score(y, u, settings)
    except ValueError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    out = {"file": str(path), "signal": signal, "input": input_, "samples": int(len(y)), **sc.as_dict()}
    if reference:
        ref = read_columns(reference, [signal])[signal]
        out["ar5_residual_ratio"] = baselines.ar_residual_ratio(y, ref[np.isfinite(ref)])
    if u is not None:
        out["coherence_deficit"] = baselines.coherence_deficit(u, y, 1.0, (0.0, 0.5))
    out["signal_lags"] = settings.own_lags
    out["lags"], out["stride"] = settings.lags, settings.stride
    if sc.validation_nmse > 0.5:
        out["warning"] = (f"the network explains only {max(0.0, 1 - sc.validation_nmse):.0%} of the signal's held-out "
                          "variance: it is mostly noise here, and a low grad_std says the model found no structure, "
                          "linear or not")
    return out, sc
