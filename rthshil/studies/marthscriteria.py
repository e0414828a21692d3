"""The maRTHS benchmark's evaluation criteria J1-J10, per axis (pure).

As the benchmark describes its evaluation (Condori Uribe et al., 2023; its code is described only
in outline, so rthshil states here what each J is), over the whole record, per axis (the
translation ``x`` and the rotation ``theta``), with ``t`` the target (the numerical
substructure's interface motion the transfer system is asked for), ``m`` the measured one, ``h``
the hybrid model's (numerical substructure and the specimen's model as one: what a perfect
transfer system would give) and ``r`` the benchmark's reference frame:

* J1 (ms): the lag ``k`` (0..199 ms) that maximises the Pearson correlation of ``m(i + k)`` with
  ``t(i)``, on the command-rate series interpolated to 1 ms;
* J2, J3: ``100 std(m - t) / std(t)``, ``100 max|m - t| / max|t|`` (tracking);
* J4: not defined by the benchmark's description: null;
* J5, J6: the same of ``m`` against ``h`` (the transfer system's effect on the hybrid model);
* J7, J9: the same of ``m`` against ``r`` (the RTHS against the reference structure);
* J8, J10: the numerical substructure's floors 2 and 3 against the reference's (the worse of the
  two floors, NRMS and peak) on ``x``; null on ``theta`` (the benchmark names no rotations of the
  floors that rthshil could match).
"""

from __future__ import annotations

import numpy as np

LAG_MS = 200


def _std(err: np.ndarray, ref: np.ndarray) -> float:
    """NaN (null in the JSON) where the reference does not move (a record's quiet start)."""
    s = float(np.std(ref))
    return 100.0 * float(np.std(err)) / s if s > 0 else float("nan")


def _peak(err: np.ndarray, ref: np.ndarray) -> float:
    s = float(np.max(np.abs(ref)))
    return 100.0 * float(np.max(np.abs(err))) / s if s > 0 else float("nan")


def delay_ms(target: np.ndarray, measured: np.ndarray, period_s: float) -> float:
    """J1: the best-correlated lag of ``measured`` behind ``target`` (ms, 1 ms resolution)."""
    t = np.arange(len(target)) * period_s
    fine = np.arange(0.0, t[-1], 0.001)
    a, b = np.interp(fine, t, target), np.interp(fine, t, measured)
    n = len(fine)
    if n < 3 or not (np.std(a) > 0 and np.std(b) > 0):
        return float("nan")  # nothing moved: no delay to find
    lags = range(min(LAG_MS, n - 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.array([np.corrcoef(b[k:], a[: n - k])[0, 1] for k in lags])
    return float(np.nanargmax(corr)) if np.any(np.isfinite(corr)) else float("nan")


def axis_criteria(target: np.ndarray, measured: np.ndarray, hybrid: np.ndarray, reference: np.ndarray,
                  period_s: float, floors: tuple[np.ndarray, np.ndarray] | None = None) -> list[float | None]:
    """J1..J10 of one axis (command-rate series of equal length; ``floors``: the numerical's and the
    reference's floors 2 and 3, (cycles, 2) each, for the translation)."""
    j8 = j10 = None
    if floors is not None:
        num, ref = floors
        j8 = max(_std(num[:, i] - ref[:, i], ref[:, i]) for i in range(2))
        j10 = max(_peak(num[:, i] - ref[:, i], ref[:, i]) for i in range(2))
    return [delay_ms(target, measured, period_s), _std(measured - target, target), _peak(measured - target, target),
            None, _std(measured - hybrid, hybrid), _peak(measured - hybrid, hybrid),
            _std(measured - reference, reference), j8, _peak(measured - reference, reference), j10]
