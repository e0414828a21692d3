"""Newmark's average-acceleration method for ``M u'' + C u' + K u = p(t)`` (pure).

The maRTHS benchmark integrates its frame this way (at 1024 Hz): unconditionally stable, no
numerical damping, and the effective stiffness ``K + 4/dt^2 M + 2/dt C`` is factored once, so a
frame with massless DOFs (its vertical and rotational ones) is solved with it each step as the
benchmark does. :class:`NewmarkStepper` takes the load at the end of each step.
"""

from __future__ import annotations

import numpy as np


class NewmarkStepper:
    def __init__(self, stiffness: np.ndarray, damping: np.ndarray, mass: np.ndarray, dt: float):
        from scipy.linalg import cho_factor

        self.k, self.c, self.m = (np.asarray(x, dtype=float) for x in (stiffness, damping, mass))
        self.dt = dt
        self._a0, self._a1, self._a2 = 4.0 / dt**2, 2.0 / dt, 4.0 / dt
        self._factor = cho_factor(self.k + self._a0 * self.m + self._a1 * self.c)
        self.n = len(self.k)
        self.reset()

    def reset(self) -> None:
        """At rest, undeformed."""
        self.u, self.v, self.a = np.zeros(self.n), np.zeros(self.n), np.zeros(self.n)

    def step(self, load_next: np.ndarray) -> np.ndarray:
        """One step to the load ``load_next`` at its end; the new displacements."""
        from scipy.linalg import cho_solve

        u, v, a = self.u, self.v, self.a
        a0, a1, a2 = self._a0, self._a1, self._a2
        p = load_next + self.m @ (a0 * u + a2 * v + a) + self.c @ (a1 * u + v)
        u1 = cho_solve(self._factor, p)
        self.v = a1 * (u1 - u) - v
        self.a = a0 * (u1 - u) - a2 * v - a
        self.u = u1
        return u1
