"""An ILC that keeps itself convergent (``ilc.tuning = "auto"``, ``--ilc auto``; pure).

Eq. 1 in the frequency domain: ``E_{j+1} = Q [1 - Lp P] E_j`` with ``P`` the transfer system
from zad to z'meas. Monotonic convergence needs ``|Q(f) (1 - Lp P(f))| < 1`` at every frequency.
:class:`AutoTuner` does, after each trial:

1. **Identify** (after the first trial it can learn from, and again after each roll-back): the
   transfer system as a gain and a delay, ``P = G exp(-i 2 pi f tau)``, ``tau`` the lag that
   best aligns z'meas with zad (least squares on the trial, 1 ms grid), ``G`` the gain at that
   lag.
2. **Choose** the cut-off of the zero-phase Butterworth Q (``|Q| = 1 / (1 + (f / fc)^(2 n))``
   run forward and back) as the largest in 0.25 Hz steps up to ``auto_max_cut_hz`` for which
   ``max_f |Q(f)(1 - Lp P(f))| <= 1 - auto_margin`` over 0..Nyquist; if none, Lp is halved.
3. **Watch**: a trial whose error is more than ``auto_growth`` times the best so far rolls the
   learned correction back to the one that gave the best trial and lowers the cut-off by
   ``auto_backoff``; that trial is not learned from. If the best correction, run again, does
   worse than it did (the transfer system changed), that trial becomes the reference. Trials
   in which a compensator beside ILC was still identifying are not compared (their transfer
   system is not the one that follows).

Every decision is kept in :attr:`AutoTuner.decisions` (trial, reason, cut-off, Lp, delay), which
the run's JSON holds as ``ilc_decisions``.
"""

from __future__ import annotations

import math

import numpy as np

from .alignment import best_lag


def estimate_delay(t: np.ndarray, command: np.ndarray, measured: np.ndarray, dt: float = 0.001,
                   max_lag_s: float = 0.3) -> tuple[float, float]:
    """(tau, G): the lag (s) that makes ``G command(t - tau)`` the best least-squares fit of
    ``measured(t)`` (both relative to their first sample), and that gain."""
    t = np.asarray(t, dtype=float)
    u = np.asarray(command, dtype=float) - command[0]
    y = np.asarray(measured, dtype=float) - measured[0]
    lags = np.arange(0.0, max_lag_s + 1e-12, dt)
    sel = t >= t[0] + lags[-1]  # one window that every lag can see
    if sel.sum() < 10:
        return 0.0, 1.0
    ts, ys = t[sel], y[sel]

    def fit(candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.interp(ts[None, :] - candidates[:, None], t, u)  # (lags, samples)
        xx = np.einsum("ij,ij->i", x, x)
        xy = x @ ys
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(xx > 0, ys @ ys - xy * xy / xx, np.inf), xy, xx  # with the best gain

    lag = lags[best_lag(lags, lambda c: fit(c)[0])]
    _, xy, xx = fit(np.array([lag]))
    return float(lag), float(xy[0] / xx[0]) if xx[0] > 0 else 1.0


def criteria(cuts: np.ndarray, order: int, lp: float, gain: float, tau: float, f: np.ndarray) -> np.ndarray:
    """``max_f |Q(f) (1 - Lp G e^{-i 2 pi f tau})|`` for the zero-phase Butterworth Q of each
    cut-off in ``cuts``."""
    q = 1.0 / (1.0 + (f[None, :] / cuts[:, None]) ** (2 * order))
    bracket = np.abs(1.0 - lp * gain * np.exp(-2j * np.pi * f * tau))
    return np.max(q * bracket[None, :], axis=1)


def criterion(fc: float, order: int, lp: float, gain: float, tau: float, f: np.ndarray) -> float:
    """:func:`criteria` for one cut-off."""
    return float(criteria(np.array([fc]), order, lp, gain, tau, f)[0])


class AutoTuner:
    def __init__(self, lp: float, order: int, period_s: float, max_cut_hz: float = 8.0, margin: float = 0.1,
                 growth: float = 1.2, backoff: float = 0.7):
        self.lp = lp
        self.order = order
        self.period = period_s
        self.max_cut = max_cut_hz
        self.margin = margin
        self.growth = growth
        self.backoff = backoff
        self.fc: float | None = None
        self.delay_s: float | None = None
        self.gain: float | None = None
        self.best_e = math.inf
        self.best_trial: int | None = None
        self.best_delta: np.ndarray | None = None
        self.decisions: list[dict] = []
        self._rolled_back = False

    def _note(self, trial: int, reason: str, **extra) -> None:
        self.decisions.append({"trial": trial, "reason": reason, "q_cut_hz": self.fc, "lp": self.lp,
                               "delay_ms": None if self.delay_s is None else self.delay_s * 1e3, **extra})

    def choose(self, trial: int, t: np.ndarray, command: np.ndarray, measured: np.ndarray) -> None:
        """Identify the transfer system from a trial and choose the cut-off (and Lp)."""
        self.delay_s, self.gain = estimate_delay(t, command, measured)
        nyquist = 0.5 / self.period
        f = np.linspace(0.01, nyquist, 2000)
        limit = 1.0 - self.margin
        cuts = np.arange(0.25, min(self.max_cut, nyquist * 0.9) + 1e-9, 0.25)
        while True:
            ok = cuts[criteria(cuts, self.order, self.lp, self.gain, self.delay_s, f) <= limit]
            if ok.size or self.lp < 1e-3:
                break
            self.lp *= 0.5
        cap = self.fc  # after a roll-back, never above the cut-off that failed
        self.fc = float(ok.max()) if ok.size else 0.25
        if cap is not None:
            self.fc = min(self.fc, cap)
        self._note(trial, "identified", gain=self.gain,
                   criterion=criterion(self.fc, self.order, self.lp, self.gain, self.delay_s, f))

    def after_trial(self, trial: int, e_rms: float, delta_used: np.ndarray) -> str:
        """What to do with the trial just ended: ``"learn"`` or ``"roll-back"`` (then
        :attr:`best_delta` is the correction to go back to and the cut-off is lower)."""
        if self._rolled_back:  # the trial that went back to the best correction: the new reference
            self._rolled_back = False
            if e_rms > self.best_e:
                self._note(trial, f"the best correction gave {e_rms:.3g} this time (was {self.best_e:.3g}): "
                                  "it is the reference from now on")
                self.best_e, self.best_trial, self.best_delta = e_rms, trial, delta_used.copy()
                return "learn"
        if e_rms < self.best_e:
            self.best_e, self.best_trial, self.best_delta = e_rms, trial, delta_used.copy()
            return "learn"
        if self.best_trial is not None and e_rms > self.growth * self.best_e:
            self.fc = max(0.25, round((self.fc or self.max_cut) * self.backoff / 0.25) * 0.25)
            self._note(trial, f"error {e_rms:.3g} grew over the best {self.best_e:.3g} (trial {self.best_trial}): "
                              "rolled back, cut-off lowered", rolled_back_to_trial=self.best_trial)
            self._rolled_back = True
            return "roll-back"
        return "learn"
