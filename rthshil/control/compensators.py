"""Delay compensators of the RTHS literature, as outer-loop blocks between the numerical command
and zad (pure: no clock, no I/O; called once per command cycle).

The hybrid loop (:class:`rthshil.hybrid.HybridLoop`) asks for the interface displacement
``x_t`` (the numerical substructure's ``z``); the transfer system delivers ``x_m`` (``z'meas``),
roughly ``x_m(t) = G x_t(t - tau)``. A compensator turns ``x_t`` into the command that makes
``x_m`` follow it. Displacements here are relative to the start (``x - z0``), in m.

* :class:`PolynomialExtrapolation`: Horiuchi et al., "Real-time hybrid experimental system
  with actuator delay compensation and its application to a piping system with energy
  absorber" (1999). The command is the Lagrange polynomial through the last ``n + 1`` targets,
  evaluated ``tau`` ahead: ``u_k = sum_i a_i x_t,k-i`` with
  ``a_i = prod_{j != i} (lambda + j) / (j - i)``, ``lambda = tau / T`` (nodes spaced further
  apart for long delays, see the class).
* :class:`AdaptiveTimeSeries`: Chae, Kazemibidokhti and Ricles, "Adaptive time series
  compensator for delay compensation of servo-hydraulic actuator systems for real-time hybrid
  simulation" (2013). ``u = a0 x_t + a1 x_t' + a2 x_t''``, the coefficients identified online
  by least squares over a sliding window: the commands ``u`` that were sent against the
  measured response and its derivatives at the same instants, ``u ~ a0 x_m + a1 x_m' + a2 x_m''``
  (an inverse model: ``a0 ~ 1/G``, ``a1 ~ tau``). The window's normal equations are kept as
  running sums (add the newest row, remove the oldest), so a cycle costs a 3 x 3 solve. The
  update is skipped while the motion is too small to identify anything, and the coefficients
  are bounded; they start from the expected delay (``a0 = 1, a1 = tau, a2 = 0``).

Derivatives are backward differences at the command period. No model of the robot is given.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Protocol

import numpy as np

from ..base.config import ConfigError
from ..model.settings import CompensatorSettings


class Compensator(Protocol):
    def reset(self) -> None:
        """A new trial (an identified model is kept)."""

    def end_trial(self) -> None:
        """The trial is over."""

    @property
    def settling(self) -> bool:
        """It is identifying now and will hold what it found later: the transfer system it makes
        will change (an ILC beside it does not compare such trials with later ones)."""
        ...

    def command(self, x_t: float, x_m: float, u_sent: float) -> float:
        """The compensated displacement for target ``x_t``; ``x_m`` is the newest measurement,
        ``u_sent`` the command sent last cycle (after any bound), all relative to the start (m)."""
        ...

    def summary(self) -> dict: ...


class NoCompensation:
    settling = False

    def reset(self) -> None:
        pass

    def end_trial(self) -> None:
        pass

    def command(self, x_t: float, x_m: float, u_sent: float) -> float:
        return x_t

    def summary(self) -> dict:
        return {"kind": "none"}


def lagrange_extrapolation(order: int, lam: float) -> list[float]:
    """Weights ``a_i`` (i = 0..order, newest first) of the polynomial through equally spaced
    samples at -i, evaluated at +lam (in sample spacings)."""
    out = []
    for i in range(order + 1):
        w = 1.0
        for j in range(order + 1):
            if j != i:
                w *= (lam + j) / (j - i)
        out.append(w)
    return out


class PolynomialExtrapolation:
    """The nodes are ``m`` command periods apart, ``m`` the smallest that keeps
    ``lambda = tau / (m T)`` at most :data:`LAMBDA_MAX`: at 4 ms a 60 ms delay is 15 periods,
    and a cubic through the last 4 periods extrapolated 15 ahead has weights in the thousands
    (every rounding and every kink of the target amplified as much). Horiuchi et al.
    extrapolated a few integration steps; spacing the nodes keeps their method in that regime."""

    LAMBDA_MAX = 2.0
    settling = False

    def __init__(self, delay_s: float, period_s: float, order: int = 1):
        self.delay_s, self.order = delay_s, order
        lam = delay_s / period_s
        self.spacing = max(1, math.ceil(lam / self.LAMBDA_MAX))
        self.weights = lagrange_extrapolation(order, lam / self.spacing)
        self.reset()

    def reset(self) -> None:
        self._hist: deque[float] = deque(maxlen=self.order * self.spacing + 1)

    def end_trial(self) -> None:
        pass

    def command(self, x_t: float, x_m: float, u_sent: float) -> float:
        h = self._hist
        h.appendleft(x_t)
        if len(h) < h.maxlen:  # not enough history yet: the target as it is
            return x_t
        m = self.spacing
        return sum(w * h[i * m] for i, w in enumerate(self.weights))

    def summary(self) -> dict:
        return {"kind": "extrapolation", "delay_ms": self.delay_s * 1e3, "order": self.order,
                "node_spacing_cycles": self.spacing, "weights": self.weights}


class AdaptiveTimeSeries:
    def __init__(self, settings: CompensatorSettings, period_s: float):
        self.settings = settings
        self.T = period_s
        self.q = max(8, round(settings.window_s / period_s))
        self.a = np.array([1.0, settings.delay_s, 0.0])
        self.trials = 0
        self.updates = 0
        self.skipped = 0
        self.bounded = 0
        self.reset()

    @property
    def adapting(self) -> bool:
        return self.settings.adapt_trials == 0 or self.trials < self.settings.adapt_trials

    @property
    def settling(self) -> bool:
        return 0 < self.settings.adapt_trials and self.trials < self.settings.adapt_trials

    def end_trial(self) -> None:
        self.trials += 1

    def reset(self) -> None:
        """A new trial: the windows empty, the coefficients as identified so far."""
        self._xt: deque[float] = deque(maxlen=3)
        self._xm: deque[float] = deque(maxlen=3)
        self._rows: deque[tuple[np.ndarray, float, float]] = deque()
        self._xtx = np.zeros((3, 3))
        self._xtu = np.zeros(3)
        self._row_prev: np.ndarray | None = None

    @staticmethod
    def _derivs(h: deque, T: float) -> np.ndarray | None:
        if len(h) < 3:
            return None
        x0, x1, x2 = h[0], h[1], h[2]
        return np.array([x0, (x0 - x1) / T, (x0 - 2.0 * x1 + x2) / (T * T)])

    def command(self, x_t: float, x_m: float, u_sent: float) -> float:
        # 1. identify: the command sent last cycle against the response measured then
        row_prev = self._row_prev
        if row_prev is not None and math.isfinite(u_sent) and self.adapting:
            self._add(row_prev, u_sent)
        self._xm.appendleft(x_m)
        row = self._derivs(self._xm, self.T)
        self._row_prev = row if row is not None and bool(np.all(np.isfinite(row))) else None
        # 2. compensate the target with the present coefficients
        self._xt.appendleft(x_t)
        d = self._derivs(self._xt, self.T)
        if d is None:
            return x_t
        return float(self.a @ d)

    def _add(self, row: np.ndarray, u: float) -> None:
        self._rows.append((row, u, float(row[0])))
        self._xtx += np.outer(row, row)
        self._xtu += row * u
        if len(self._rows) > self.q:
            old, uo, _ = self._rows.popleft()
            self._xtx -= np.outer(old, old)
            self._xtu -= old * uo
        if len(self._rows) < self.q:
            return
        xs = [r[2] for r in self._rows]
        if max(xs) - min(xs) < self.settings.min_motion_m:
            self.skipped += 1
            return
        # scale the columns (m, m/s, m/s^2 differ by orders) before solving
        scale = np.sqrt(np.maximum(np.diag(self._xtx), 1e-300))
        m = self._xtx / np.outer(scale, scale)
        try:
            a = np.linalg.solve(m + 1e-9 * np.eye(3), self._xtu / scale) / scale
        except np.linalg.LinAlgError:
            self.skipped += 1
            return
        lo, hi = self.settings.a0_range
        b = np.array([min(max(a[0], lo), hi), min(max(a[1], 0.0), self.settings.a1_max_s),
                      min(max(a[2], -self.settings.a2_max_s2), self.settings.a2_max_s2)])
        if not np.all(np.isfinite(a)):
            self.skipped += 1
            return
        if not np.array_equal(a, b):
            self.bounded += 1
        self.a = b
        self.updates += 1

    def summary(self) -> dict:
        return {"kind": "ats", "a0": float(self.a[0]), "a1_s": float(self.a[1]), "a2_s2": float(self.a[2]),
                "updates": self.updates, "skipped_small_motion": self.skipped, "bounded": self.bounded,
                "window_cycles": self.q, "adapted_trials": min(self.trials, self.settings.adapt_trials or self.trials)}


def make_compensator(settings: CompensatorSettings, period_s: float) -> Compensator:
    """The compensator of ``settings``; its delay must be known by now (``compensator.delay_s``,
    which the transfer system's settings fill in: :meth:`rthshil.transfer.settings.TransferSettings.applied_to`)."""
    if settings.kind != "none" and settings.delay_s is None:
        raise ConfigError(f"compensator.kind = '{settings.kind}' needs the delay it compensates: set compensator.delay_s "
                          "(--compensator-delay-ms; against a real KR C4, the delay rthshil bench latency measures)")
    if settings.kind == "extrapolation":
        return PolynomialExtrapolation(settings.delay_s, period_s, settings.order)
    if settings.kind == "ats":
        return AdaptiveTimeSeries(settings, period_s)
    return NoCompensation()
