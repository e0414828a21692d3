"""The MIMO option of the multi-axis ILC: Eq. 1 learning through the identified coupled loop.

Decentralised, each axis learns from its own error (``dILC_i += Lp e_i``). Where the axes couple,
a correction on one axis moves the others: through the specimen (a coupled stiffness) and the
numerical substructure (a coupled receptance) the measured motion of one axis feeds the force and
so the target of every axis. With the loop linearised at the trial's data,

    e_{j+1} = e_j - P(f) (dILC_{j+1} - dILC_j),

``G(f) = diag(exp(-j 2 pi f tau_i))`` the transfer system of each axis (its round-trip delay
``tau_i``, from command to measurement), ``K(f) = Ks + j w Cs - w^2 Ms`` the specimen's dynamic
stiffness and ``H(f)`` the numerical substructure's receptance (its matrices). The specimen feels
the flange's motion before the robot reports it: by the measurement lag ``tau_m`` (the KR C4's
``RIst`` trails the motion; the force sensor does not), so in the force path the transfer system
is ``G_a = diag(exp(-j 2 pi f (tau_i - tau_m)))``, command to actual motion:

    P = G + (I - G) W H K G_a,   W = (I + H K G_a)^-1.

The MIMO option learns from ``L e`` instead of ``e``, with

    L = P^-1 D,   D = diag(max(|P_11|, 1), ..., max(|P_nn|, 1))

(evaluated per frequency, the trial zero-padded to twice its length); each axis' own ``Lp`` and
``Q`` then act as in Eq. 1: ``dILC_{j+1} = Q (Lp L e_j + dILC_j)``. In the model the trial-to-trial
error then moves by ``I - Lp D``: decoupled, every axis without its loop's phase, and each at the
loop gain it has alone where that is above 1 (the gain decentralised learning sees too), else at
1 (the inverse's). Per frequency and axis ``1 - Lp d_i <= min(|1 - Lp P_ii|, 1 - Lp)`` while
``Lp d_i <= 1``: in the model never slower than decentralised learning on an uncoupled axis, nor
than learning from ``P^-1 e``. ``P^-1`` alone learns at ``1 - Lp`` everywhere: slower where an
axis' loop gain is above 1, as theta's is at the maRTHS frame's 2.5 Hz mode, where most of its
error is. For one axis and no specimen stiffness, ``L`` is a
phase lead of ``tau``: the lead of the one-axis ILC (``ilc.lead_s``).

Identified once, from the first trial it learns from (:meth:`MimoLearning.identify`): ``tau_i`` by
the cross-correlation of command and measurement; ``tau_m`` as the lag that best explains the
measured force by a stiffness of the measured motion advanced by it (:func:`measurement_lag`; 0
where that does not time it, a specimen of masses or a contact, and the summary says so);
``Ks``, ``Cs`` and ``Ms`` by least squares of the measured force against the measured motion
advanced by ``tau_m`` (each axis on its own when the axes moved too alike to tell their coupling
apart; the contact specimen's non-linearity is averaged into them). Fitted against the motion as
reported, a stiff specimen's force would be read as a large damping and mass (``Ks tau_m`` and
``Ks tau_m^2 / 2``: 50 and 16 times the maRTHS specimen's). The NPC and the task-space P are
left out of the model (``Lp`` < 1 gives the margin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.multinumerical import interface_receptance
from ..model.multiscenario import MultiAxisScenario
from .multirecord import MultiAxisRecord

MAX_DELAY_S = 0.25
MAX_CONDITION = 1e3


@dataclass(frozen=True)
class CoupledLoop:
    """What the MIMO option identified: per-axis round-trip delays (s), the measurement lag (s),
    the specimen's K, C and M."""

    delay_s: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    mass: np.ndarray
    coupled: bool  # the specimen's coupling was identifiable (else each axis on its own motion)
    measurement_lag_s: float = 0.0
    lag_identified: bool = True  # else the lag is 0: the specimen fitted against the motion as measured

    def summary(self) -> dict:
        return {"delay_ms": (self.delay_s * 1e3).round(3).tolist(),
                "measurement_lag_ms": round(self.measurement_lag_s * 1e3, 3),
                "measurement_lag_identified": self.lag_identified, "stiffness": self.stiffness.tolist(),
                "damping": self.damping.tolist(), "mass": self.mass.tolist(), "specimen_coupling_identified":
                self.coupled}


def specimen_fit(x: np.ndarray, v: np.ndarray, a: np.ndarray, f: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """``f ~ Ks x + Cs v + Ms a`` by least squares (each (cycles, n)). When the axes moved too much
    alike to tell their couplings apart (the regressors' condition number above
    :data:`MAX_CONDITION`), each axis' force is fitted on its own motion alone (diagonal
    matrices) and ``coupled`` is False."""
    n = x.shape[1]
    regressors = np.hstack([x, v, a])
    scale = np.linalg.norm(regressors, axis=0)
    scale[scale == 0] = 1.0
    if np.linalg.cond(regressors / scale) < MAX_CONDITION:
        coef, *_ = np.linalg.lstsq(regressors / scale, f, rcond=None)
        coef = (coef / scale[:, None]).T  # (n, 3n)
        mats = [coef[:, i * n:(i + 1) * n] for i in range(3)]
        return (*(0.5 * (m + m.T) for m in mats), True)
    ks, cs, ms = (np.zeros((n, n)) for _ in range(3))
    for j in range(n):
        r = np.column_stack([x[:, j], v[:, j], a[:, j]])
        sc = np.linalg.norm(r, axis=0)
        sc[sc == 0] = 1.0
        coef, *_ = np.linalg.lstsq(r / sc, f[:, j], rcond=None)
        ks[j, j], cs[j, j], ms[j, j] = coef / sc
    return ks, cs, ms, False


def advanced(x: np.ndarray, lag_s: float, period_s: float, samples: int) -> np.ndarray:
    """The first ``samples`` rows of ``x`` (cycles, n) advanced by ``lag_s``: ``x(t + lag)``,
    linear between samples."""
    t = np.arange(len(x)) * period_s
    return np.column_stack([np.interp(t[:samples] + lag_s, t, x[:, j]) for j in range(x.shape[1])])


def measurement_lag(x: np.ndarray, f: np.ndarray, period_s: float, max_lag_s: float) -> float | None:
    """The lag (s, in [0, ``max_lag_s``]) by which the measured motion ``x`` trails the motion that
    made the force ``f`` (both (cycles, n)): the one whose advanced motion explains ``f`` best by a
    stiffness (least squares; a grid of 0.25 ms, then a bounded search about its best). None when
    the best is at either end of the range (a specimen a stiffness does not time: a hanging mass, a
    contact), or nothing moved."""
    from scipy.optimize import minimize_scalar

    if max_lag_s <= 0 or not np.any(x) or not np.any(f):
        return None
    samples = len(x) - int(np.ceil(max_lag_s / period_s)) - 1
    if samples < 3 * x.shape[1]:
        return None
    fit = f[:samples]

    def residual(lag: float) -> float:
        xl = advanced(x, lag, period_s, samples)
        coef, *_ = np.linalg.lstsq(xl, fit, rcond=None)
        return float(np.sum((fit - xl @ coef) ** 2))

    grid = np.arange(0.0, max_lag_s + 1e-12, 2.5e-4)
    best = int(np.argmin([residual(g) for g in grid]))
    if best == 0 or best == len(grid) - 1:
        return None
    lo, hi = grid[best - 1], grid[best + 1]
    return float(minimize_scalar(residual, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6}).x)


def round_trip_delay(command: np.ndarray, measured: np.ndarray, period_s: float) -> float:
    """The lag (s) at which ``measured`` best matches ``command`` (both from their start; a
    parabola through the correlation's peak for a fraction of a sample)."""
    u, y = command - command[0], measured - measured[0]
    max_lag = min(len(u) - 2, int(MAX_DELAY_S / period_s))
    if max_lag < 1 or not np.any(u) or not np.any(y):
        return 0.0
    c = np.array([np.dot(u[: len(u) - m], y[m:]) for m in range(max_lag + 1)])
    m = int(np.argmax(c))
    frac = 0.0
    if 0 < m < max_lag:
        den = c[m - 1] - 2 * c[m] + c[m + 1]
        frac = 0.5 * (c[m - 1] - c[m + 1]) / den if den != 0 else 0.0
    return (m + frac) * period_s


class MimoLearning:
    def __init__(self, scenario: MultiAxisScenario, cycles: int):
        self.scenario = scenario
        self.cycles = cycles
        self.period_s = scenario.solver.command_period_s
        self.loop: CoupledLoop | None = None
        self._learning: np.ndarray | None = None

    def identify(self, rec: MultiAxisRecord) -> CoupledLoop:
        c, n, T = rec.cycles_done, len(rec.axes), self.period_s
        u, y = rec.z_command[:c], rec.z_meas[:c]
        delay = np.array([round_trip_delay(u[:, j], y[:, j], T) for j in range(n)])
        moving = np.std(u, axis=0) > 0
        if moving.any():
            delay[~moving] = float(np.mean(delay[moving]))
        idx = np.clip(np.arange(c) * rec.every, 0, max(rec.steps_done - 1, 0))
        f = rec.force_meas[idx] - rec.force_start
        x = y - rec.z0
        found = measurement_lag(x, f, T, float(np.min(delay)))
        lag = 0.0 if found is None else found  # not identified: the force against the motion as measured
        samples = c - int(np.ceil(lag / T)) - 1  # the motion the force was made by: as measured, advanced
        x = advanced(x, lag, T, samples)
        v = np.gradient(x, T, axis=0)
        a = np.gradient(v, T, axis=0)
        ks, cs, ms, coupled = specimen_fit(x, v, a, f[:samples])
        self.loop = CoupledLoop(delay, ks, cs, ms, coupled, lag, found is not None)
        self._learning = self.learning_function(self.loop)
        return self.loop

    def loop_response(self, loop: CoupledLoop) -> np.ndarray:
        """``P(f)`` on the padded trial's frequencies (:meth:`frequencies`): shape (len(f), n, n)."""
        f = self.frequencies()
        n = len(loop.delay_s)
        w = 2.0 * np.pi * f
        g = np.zeros((len(f), n, n), dtype=complex)
        g[:, range(n), range(n)] = np.exp(-1j * w[:, None] * loop.delay_s[None, :])
        g_actual = np.zeros_like(g)  # command to the motion the specimen feels
        g_actual[:, range(n), range(n)] = np.exp(-1j * w[:, None] * (loop.delay_s - loop.measurement_lag_s)[None, :])
        k = (loop.stiffness[None] + 1j * w[:, None, None] * loop.damping[None]
             - (w * w)[:, None, None] * loop.mass[None])
        h = interface_receptance(self.scenario, f)
        eye = np.eye(n)[None]
        hkg = h @ k @ g_actual
        return g + (eye - g) @ np.linalg.solve(eye + hkg, hkg)

    def learning_function(self, loop: CoupledLoop) -> np.ndarray:
        """``L(f) = P(f)^-1 D(f)``, ``D = diag(max(|P_ii|, 1))``: shape (len(f), n, n)."""
        p = self.loop_response(loop)
        n = p.shape[1]
        gain = np.zeros_like(p)
        gain[:, range(n), range(n)] = np.maximum(np.abs(p[:, range(n), range(n)]), 1.0)
        return np.linalg.inv(p) @ gain

    def frequencies(self) -> np.ndarray:
        """The frequencies (Hz) of the trial zero-padded to twice its length."""
        return np.fft.rfftfreq(2 * self.cycles, self.period_s)

    def learning_error(self, rec: MultiAxisRecord) -> np.ndarray:
        """``L e`` over the trial (cycles, n); identifies the loop from ``rec`` the first time."""
        if self._learning is None:
            self.identify(rec)
        assert self._learning is not None
        e = rec.e_track[: rec.cycles_done]
        n_fft = 2 * self.cycles
        spectrum = np.fft.rfft(e, n=n_fft, axis=0)
        out = np.einsum("fij,fj->fi", self._learning, spectrum)
        return np.fft.irfft(out, n=n_fft, axis=0)[: rec.cycles_done]
