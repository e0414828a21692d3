"""Classic baselines beside the gradient method, on the same data.

* AR residual test (the LA-14393 baseline): fit an AR(5) model of the response on a reference
  (baseline) record; the score of a record is the standard deviation of that model's one-step
  residual on it, relative to the residual on the reference itself. It rises with *any* change
  of the dynamics, linear or not: damage detection rather than nonlinearity detection.
* Coherence between the input and the response (``scipy.signal.coherence``): 1 for a linear
  system without noise; nonlinearity moves energy to frequencies the input does not explain.
  The score is ``1 - mean coherence`` over the excitation band.
"""

from __future__ import annotations

import numpy as np
from scipy import signal


def ar_fit(y: np.ndarray, order: int = 5) -> np.ndarray:
    x = np.column_stack([y[order - k: len(y) - k] for k in range(1, order + 1)])
    coef, *_ = np.linalg.lstsq(x, y[order:], rcond=None)
    return coef


def ar_residual_std(y: np.ndarray, coef: np.ndarray) -> float:
    order = len(coef)
    x = np.column_stack([y[order - k: len(y) - k] for k in range(1, order + 1)])
    return float(np.std(y[order:] - x @ coef))


def ar_residual_ratio(y: np.ndarray, reference: np.ndarray, order: int = 5) -> float:
    """Residual std of the reference's AR model on ``y`` over that on the reference (both
    normalised by their own std first, as in LA-14393, so the level of excitation does not count)."""
    yn, rn = (y - y.mean()) / y.std(), (reference - reference.mean()) / reference.std()
    coef = ar_fit(rn, order)
    return ar_residual_std(yn, coef) / ar_residual_std(rn, coef)


def coherence_deficit(u: np.ndarray, y: np.ndarray, fs: float, band: tuple[float, float]) -> float:
    f, coh = signal.coherence(u, y, fs=fs, nperseg=512)
    sel = (f >= band[0]) & (f <= band[1])
    return float(1.0 - np.mean(coh[sel]))
