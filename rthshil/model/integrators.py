"""Fixed-step integrators: ode3 (Bogacki-Shampine), RK4, ode8 (Dormand-Prince 8), exact.

Two ways to use them:

* :func:`rk_step` advances any ODE ``y' = f(t, y)`` by one explicit Runge-Kutta step.
* :class:`LinearStepper` advances a linear system ``s' = A s + Bp p(t) + Bh u`` whose
  input splits into a *prescribed* part ``p(t)`` (known in advance, e.g. the base motion)
  and a *held* part ``u`` (constant over the step, e.g. the measured force, zero-order
  hold). For an explicit Runge-Kutta method on a linear system the step is itself linear:
  ``s+ = Phi s + sum_c Gc p(t + c h) + H u``. The stepper runs the Butcher tableau once on
  matrices to find ``Phi``, ``Gc`` and ``H``; the result is the same RK method to rounding
  (tests hold it to that), at the cost of one small matrix-vector product per step.
  ``method="exact"`` uses the state-transition matrix instead (``scipy.linalg.expm``, Van
  Loan's block form): exact for the held input under zero-order hold and for the prescribed
  input under first-order hold (linear between the step's ends).

ode8: Simulink's ode8 is the 13-stage Dormand-Prince RK8(7); here the 12-stage 8th-order
Dormand-Prince method of Hairer's DOP853 is used, with the coefficients SciPy ships for its
``DOP853`` solver. Both are 8th order; results differ at the level of their local error.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .linear import issparse

# A step matrix kept sparse when at most this share of its entries is nonzero (a matrix-vector
# product with it then costs less than the dense one).
SPARSE_DENSITY = 0.25
# The exact step matrix of a sparse model: entries below this fraction of its largest are
# dropped. Each is below the rounding of the sums it would add to (the state's entries are
# added to in double precision, eps = 2.2e-16), so the step is unchanged to rounding; what is
# left is banded and sparse for a chain or a shear building.
EXACT_DROP = 1e-18


@dataclass(frozen=True)
class Tableau:
    """An explicit Butcher tableau (``a`` strictly lower triangular)."""

    name: str
    order: int
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


_BS3 = Tableau(
    "ode3",
    3,
    np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.75, 0.0]]),
    np.array([2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0]),
    np.array([0.0, 0.5, 0.75]),
)
_RK4 = Tableau(
    "rk4",
    4,
    np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]], dtype=float),
    np.array([1.0, 2.0, 2.0, 1.0]) / 6.0,
    np.array([0.0, 0.5, 0.5, 1.0]),
)


@functools.cache
def _dormand_prince_8() -> Tableau:
    """Dormand-Prince 8(5,3), SciPy's DOP853 coefficients (loading them loads scipy.integrate,
    0.3 s: only when ode8 is asked for)."""
    from scipy.integrate._ivp import dop853_coefficients as dop853

    n = dop853.N_STAGES
    return Tableau("ode8", 8, np.array(dop853.A[:n, :n], dtype=float), np.array(dop853.B, dtype=float),
                   np.array(dop853.C[:n], dtype=float))


TABLEAUS: dict[str, Callable[[], Tableau]] = {"ode3": lambda: _BS3, "rk4": lambda: _RK4, "ode8": _dormand_prince_8}
METHODS = (*TABLEAUS, "exact")


def tableau(name: str) -> Tableau:
    try:
        make = TABLEAUS[name]
    except KeyError:
        raise ValueError(f"unknown integrator '{name}' (choose from {', '.join(METHODS)})") from None
    return make()


def rk_step(
    f: Callable[[float, np.ndarray], np.ndarray], t: float, y: np.ndarray, h: float, tab: Tableau
) -> np.ndarray:
    """One explicit Runge-Kutta step of ``y' = f(t, y)`` from ``t`` to ``t + h``."""
    k: list[np.ndarray] = []
    for i in range(len(tab.b)):
        yi = y
        for j in range(i):
            if tab.a[i, j] != 0.0:
                yi = yi + h * tab.a[i, j] * k[j]
        k.append(np.asarray(f(t + tab.c[i] * h, yi)))
    out = y
    for bi, ki in zip(tab.b, k):
        if bi != 0.0:
            out = out + h * bi * ki
    return out


class LinearStepper:
    """One fixed step of ``s' = A s + Bp p(t) + Bh u`` as ``s+ = Phi s + sum Gc p_c + H u``.

    ``stage_times`` are the fractions ``c`` of the step at which the prescribed input is
    sampled (ode3: 0, 1/2, 3/4; exact: 0 and 1).
    """

    def __init__(self, a, bp: np.ndarray, bh: np.ndarray, h: float, method: str):
        """``a`` dense or ``scipy.sparse``; a sparse ``a`` gives a sparse ``phi`` where that is
        cheaper (:data:`SPARSE_DENSITY`), else a dense one."""
        is_sparse = issparse(a)
        if is_sparse:
            from scipy import sparse

            a = sparse.csr_matrix(a, dtype=float)
        else:
            a = np.atleast_2d(np.asarray(a, dtype=float))
        bp, bh = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (bp, bh))
        self.method = method
        self.h = h
        if method == "exact":
            self.phi, gp, self.h_held = _exact_matrices(a.toarray() if is_sparse else a, bp, bh, h)
            if is_sparse:
                big = np.abs(self.phi).max()
                self.phi[np.abs(self.phi) < EXACT_DROP * big] = 0.0
            self.stage_times = np.array([0.0, 1.0])
            self.g = gp
        else:
            tab = tableau(method)
            self.phi, g_stage, self.h_held = _rk_matrices(a, bp, bh, h, tab)
            # Stages that sample the input at the same instant share one matrix.
            times = np.unique(tab.c)
            self.stage_times = times
            self.g = np.stack(
                [sum(g_stage[i] for i in range(len(tab.c)) if tab.c[i] == c) for c in times]
            )
        self.phi = _sparse_if_cheaper(self.phi)

    @property
    def sparse(self) -> bool:
        return issparse(self.phi)

    def prescribed_forcing(self, p: Callable[[np.ndarray], np.ndarray], t0: np.ndarray) -> np.ndarray:
        """Per-step prescribed contribution ``sum_c Gc p(t0 + c h)`` for many steps at once.

        ``p`` maps an array of times (k,) to inputs (k, m). Returns shape (len(t0), n).
        """
        t0 = np.asarray(t0, dtype=float)
        out = np.zeros((len(t0), self.phi.shape[0]))
        for c, gc in zip(self.stage_times, self.g):
            out += p(t0 + c * self.h) @ gc.T
        return out

    def step(self, s: np.ndarray, forcing: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.phi @ s + forcing + self.h_held @ u

    def prescribed_matrix(self) -> np.ndarray:
        """``[G_c0 | G_c1 | ...]`` (n, stages x m): times the step's stacked input samples it is
        the prescribed contribution of one step (what :meth:`prescribed_forcing` sums)."""
        return np.concatenate(list(self.g), axis=1)

    def prescribed_samples(self, p: Callable[[np.ndarray], np.ndarray], t0: np.ndarray) -> np.ndarray:
        """The inputs at each step's stage times, stacked as :meth:`prescribed_matrix` wants:
        shape (len(t0), stages x m)."""
        t0 = np.asarray(t0, dtype=float)
        return np.concatenate([p(t0 + c * self.h) for c in self.stage_times], axis=1)


def _sparse_if_cheaper(m):
    """``m`` as CSR if at most :data:`SPARSE_DENSITY` of it is nonzero, else dense; subnormal
    entries flushed to zero (they slow every product with them down, and add nothing)."""
    if issparse(m):
        from scipy import sparse

        m = sparse.csr_matrix(m)
        m.data[np.abs(m.data) < np.finfo(float).tiny] = 0.0
        m.eliminate_zeros()
        return m if m.nnz <= SPARSE_DENSITY * m.shape[0] * m.shape[1] else m.toarray()
    m = np.array(m, dtype=float)
    m[np.abs(m) < np.finfo(float).tiny] = 0.0
    if m.shape[0] >= 64 and np.count_nonzero(m) <= SPARSE_DENSITY * m.size:
        from scipy import sparse

        return sparse.csr_matrix(m)
    return m


def spectral_radius(phi, steps: int = 4000, seed: int = 0) -> float:
    """The largest |eigenvalue| of a step matrix: exactly (dense eigenvalues) up to 400 states;
    beyond, the growth rate of ``steps`` steps from a random state (power iteration),
    ``(|phi^N v| / |v|)^(1/N)``. That is what an experiment of N steps from a disturbed state
    sees: above 1 a disturbance grows by the rate^N, the instability of an explicit method on
    too stiff a model showing as a rate well above 1 within a few hundred steps. (ARPACK is
    no help here: a lightly damped model's slow modes crowd the unit circle, where it does not
    converge.)"""
    n = phi.shape[0]
    if n <= 400:
        dense = phi.toarray() if issparse(phi) else phi
        return float(np.max(np.abs(np.linalg.eigvals(dense))))
    v = np.random.default_rng(seed).standard_normal(n)
    v /= np.linalg.norm(v)
    log_growth = 0.0
    for _ in range(steps):
        v = phi @ v
        norm = float(np.linalg.norm(v))
        if not norm > 0 or not np.isfinite(norm):
            return 0.0 if norm == 0 else float("inf")
        log_growth += np.log(norm)
        v /= norm
    return float(np.exp(log_growth / steps))


def _rk_matrices(a, bp, bh, h, tab: Tableau):
    """Run the tableau symbolically: every stage derivative is linear in s, p_i and u.
    ``a`` may be sparse: the state's matrices then stay sparse (a banded ``a`` of a chain
    gives a banded ``phi``, its band as wide as the method has stages)."""
    n, mp, mh = a.shape[0], bp.shape[1], bh.shape[1]
    stages = len(tab.b)
    if issparse(a):
        from scipy import sparse

        eye = sparse.identity(n, format="csr")
    else:
        eye = np.eye(n)
    ks: list = []  # Ki = Ps s + sum_l Pp[l] p_l + Ph u
    kp: list[np.ndarray] = []  # (stages, n, mp)
    kh: list[np.ndarray] = []
    for i in range(stages):
        ys = eye
        yp = np.zeros((stages, n, mp))
        yh = np.zeros((n, mh))
        for j in range(i):
            w = h * tab.a[i, j]
            if w != 0.0:
                ys = ys + w * ks[j]
                yp = yp + w * kp[j]
                yh = yh + w * kh[j]
        ks.append(a @ ys)
        kpi = np.stack([a @ yp[l] for l in range(stages)])
        kpi[i] += bp
        kp.append(kpi)
        kh.append(a @ yh + bh)
    phi = eye + h * sum(bi * k for bi, k in zip(tab.b, ks))
    gp = h * sum(bi * k for bi, k in zip(tab.b, kp))
    gh = h * sum(bi * k for bi, k in zip(tab.b, kh))
    return phi, gp, gh


def _exact_matrices(a, bp, bh, h):
    """Van Loan: expm of [[A, Bp, 0, Bh], [0, 0, I/h, 0], [0, 0, 0, 0], [0, 0, 0, 0]] h."""
    n, mp, mh = a.shape[0], bp.shape[1], bh.shape[1]
    size = n + 2 * mp + mh
    big = np.zeros((size, size))
    big[:n, :n] = a
    big[:n, n : n + mp] = bp
    big[:n, n + 2 * mp :] = bh
    big[n : n + mp, n + mp : n + 2 * mp] = np.eye(mp) / h
    from scipy.linalg import expm

    e = expm(big * h)
    e[np.abs(e) < np.finfo(float).tiny] = 0.0  # subnormals: slow in every product, worth nothing
    phi = e[:n, :n]
    gam1 = e[:n, n : n + mp]  # integral of e^{A s} ds Bp
    gam2 = e[:n, n + mp : n + 2 * mp]  # the ramp's share
    held = e[:n, n + 2 * mp :]
    # p(t) = p0 + (p1 - p0) s/h  =>  s+ = Phi s + (gam1 - gam2) p0 + gam2 p1 + held u
    return phi, np.stack([gam1 - gam2, gam2]), held
