"""Transport delays of a transfer system (pure: no clock, no I/O).

Signal flow of one virtual trial (Fig. 3 of Kist et al.): the hybrid loop's command ``zad``
(every 4 ms) passes the *pre-processing* delay, the actuator tracks it at 1 kHz and moves
the specimen, and the actuator position passes the *post-processing* delay to become
``z'meas``. The paper uses the same delay tau on both sides, 2 tau in total.

:class:`TransportDelay` is Simulink's Transport Delay: it returns its input of ``tau``
seconds ago, linearly interpolated between the samples it was given. The 4 ms command
therefore reaches the actuator as a piecewise-linear reference (what a robot's
interpolator makes of it), and a delay of at least one command period is exact for the
delayed samples themselves. Before the first sample, and for a delay shorter than the
sample spacing, the value is held. (A delay that varies from sample to sample is
:class:`rthshil.transfer.krc4.VaryingDelay`.)
"""

from __future__ import annotations

import math


class TransportDelay:
    """Pure delay of ``tau_s`` with linear interpolation between pushed samples."""

    def __init__(self, tau_s: float, capacity: int = 4096):
        if tau_s < 0.0 or not math.isfinite(tau_s):
            raise ValueError("a delay must be finite and non-negative")
        self.tau = tau_s
        self._t = [0.0] * capacity
        self._x = [0.0] * capacity
        self._cap = capacity
        self.reset(0.0)

    @property
    def earliest_s(self) -> float:
        """The shortest delay a sample can have (s): how far a plant may run ahead of its commands."""
        return self.tau

    def reset(self, x0: float) -> None:
        """Empty the line; its output is ``x0`` until samples say otherwise."""
        self._n = 0  # samples pushed
        self._x0 = x0
        self._i = 0  # search hint: index of the newest sample at or before the last query

    def sample_times(self) -> list[float]:
        """The times (s) of the samples kept, oldest first (a varying delay's: their arrivals)."""
        n, cap = self._n, self._cap
        return [self._t[i % cap] for i in range(max(0, n - cap), n)]

    def push(self, t: float, x: float) -> None:
        """Append the input value ``x`` at time ``t`` (s, non-decreasing)."""
        j = self._n % self._cap
        self._t[j] = t
        self._x[j] = x
        self._n += 1

    def value(self, t: float) -> float:
        """The delayed signal at time ``t``: input at ``t - tau``, interpolated."""
        ts = t - self.tau
        n = self._n
        if n == 0:
            return self._x0
        cap, tt, xx = self._cap, self._t, self._x
        first = max(0, n - cap)
        if ts < tt[first % cap]:
            return self._x0 if first == 0 else xx[first % cap]
        i = max(self._i, first)
        while i + 1 < n and tt[(i + 1) % cap] <= ts:
            i += 1
        self._i = i
        if i + 1 >= n:
            return xx[i % cap]
        ta, tb = tt[i % cap], tt[(i + 1) % cap]
        xa, xb = xx[i % cap], xx[(i + 1) % cap]
        return xa + (xb - xa) * (ts - ta) / (tb - ta)
