"""Normalized passivity control (Eq. 2 of Kist et al.).

Powers at the two interfaces of the transfer system (velocities up, forces pulling down):

    P_EXP = z'dot_meas F'        (what the transfer system delivers to the specimen)
    P_NUM = zdot F'ad            (what the numerical substructure hands to the transfer system)
    P_error = P_EXP - P_NUM,   P_tot = P_EXP + P_NUM

If the filtered error power is positive the transfer system is active (it adds energy) and
a damping force is added to the feedback, ``F'ad = F' + Fd``:

    Fd = Gd (P~error / |P~tot|) zdot   if P~error > 0,   else 0                  (2)

``~`` is a first-order low-pass of time constant T_LP (its discrete coefficients come from
``scipy.signal.cont2discrete``; the recursion is written out because it runs per sample on
the hot path). Fd has the sign of zdot, so ``-Fd`` on the numerical mass always dissipates.

The guard. P~tot crosses zero whenever the velocities or forces change sign, and the
quotient in Eq. 2 then grows without bound: one sample can ask for kilonewtons. The
normalised gain ``r = P~error / |P~tot|`` lies in [0, 1] while both powers share a sign
and exceeds 1 only when they have opposite signs, i.e. near such crossings. The guard
(i) divides by ``max(|P~tot|, power_floor_w)``, (ii) caps ``r`` at ``ratio_max`` (1 by
default, so the damping never exceeds Gd, the damper the user tuned) and (iii) bounds
``|Fd|`` by ``force_max_n``. Setting ``ratio_max`` and ``force_max_n`` very large and
``power_floor_w = 0`` gives the unguarded Eq. 2 (tests and the README show the difference).
"""

from __future__ import annotations

import math
from typing import Sequence

from ..model.settings import NpcSettings


def first_order_lowpass(time_constant_s: float, dt_s: float) -> tuple[float, float]:
    """Coefficients (a, b) of ``y[k+1] = a y[k] + b x[k]`` for 1/(T s + 1) under ZOH:
    ``a = exp(-dt/T)``, ``b = 1 - a`` (what ``scipy.signal.cont2discrete(..., method="zoh")``
    gives, in closed form, to rounding; a test holds them equal, and a start-up does not import
    scipy.signal). ``b`` by ``expm1``, exact to the last bit where ``1 - a`` would cancel."""
    x = -dt_s / time_constant_s
    return math.exp(x), -math.expm1(x)


class PassivityController:
    """Eq. 2, stepped once per integrator step; keeps its filter states and totals."""

    def __init__(self, settings: NpcSettings, dt_s: float):
        self.settings = settings
        self.dt = dt_s
        self.gd = settings.gd_kg_per_s
        self.t_lp_s = settings.t_lp_s
        self._a, self._b = first_order_lowpass(settings.t_lp_s, dt_s)
        g = settings.guard
        self.ratio_max, self.floor, self.force_max = g.ratio_max, g.power_floor_w, g.force_max_n
        self.enabled = settings.enabled
        self.reset()

    def set_time_constant(self, t_lp_s: float) -> None:
        """A new T_LP (s) for the power filters (the auto tuner's, between trials)."""
        if not (math.isfinite(t_lp_s) and t_lp_s > 0):
            raise ValueError(f"the NPC's filter time constant must be positive, got {t_lp_s}")
        self.t_lp_s = t_lp_s
        self._a, self._b = first_order_lowpass(t_lp_s, self.dt)

    @property
    def coefficients(self) -> tuple[float, float]:
        """``(a, b)`` of the power filters' recursion ``y[k+1] = a y[k] + b x[k]``."""
        return self._a, self._b

    def reset(self) -> None:
        self.p_error = 0.0  # filtered, W
        self.p_total = 0.0  # filtered, W
        self.force = 0.0  # last Fd, N
        self.guard_hits = 0

    def step(self, zdot: float, zdot_meas: float, force_meas: float, force_ad: float) -> float:
        """Fd (N) for this step from the velocities (m/s) and forces (N) of its start.

        ``force_ad`` is the F'ad fed back in the previous step (P_NUM uses it: the force
        of this step is not known before Fd is).
        """
        p_exp = zdot_meas * force_meas
        p_num = zdot * force_ad
        a, b = self._a, self._b
        # Output of the filter for this step, then the state update (ZOH discretisation).
        pe, pt = self.p_error, self.p_total
        self.p_error = a * pe + b * (p_exp - p_num)
        self.p_total = a * pt + b * (p_exp + p_num)
        pe, pt = self.p_error, self.p_total
        if not self.enabled or not pe > 0.0:
            self.force = 0.0
            return 0.0
        denom = abs(pt)
        if denom < self.floor:
            denom = self.floor
            self.guard_hits += 1
        ratio = pe / denom if denom > 0.0 else math.inf
        if ratio > self.ratio_max:
            ratio = self.ratio_max
            self.guard_hits += 1
        fd = self.gd * ratio * zdot
        if fd > self.force_max:
            fd = self.force_max
        elif fd < -self.force_max:
            fd = -self.force_max
        if fd != fd:  # 0 * inf when unguarded and at rest
            fd = 0.0
        self.force = fd
        return fd


class PassivityBank:
    """Eq. 2 on several axes at once, each axis its own observer: its own gain, filter time
    constant, guard, filtered powers and guard count (the settings of :class:`PassivityController`,
    one per axis). :meth:`step` runs every axis' recursion in one loop of floats (the multi-axis
    hot path: one call per step instead of one per axis and step) and returns ``F'ad = F' + Fd``
    beside ``Fd``."""

    def __init__(self, settings: Sequence[NpcSettings], dt_s: float):
        self.controllers = [PassivityController(s, dt_s) for s in settings]  # parameters per axis
        self.n = len(self.controllers)
        self._load()
        self.reset()

    def _load(self) -> None:
        c = self.controllers
        self._params = [(*p.coefficients, p.enabled, p.gd, p.floor, p.ratio_max, p.force_max) for p in c]

    def axis(self, j: int) -> "BankAxis":
        """Axis ``j``'s filter time constant, as the auto tuner sets it (:func:`apply_design`)."""
        return BankAxis(self, j)

    def set_time_constant(self, j: int, t_lp_s: float) -> None:
        """A new T_LP (s) for axis ``j``'s power filters (the auto tuner's, between trials)."""
        self.controllers[j].set_time_constant(t_lp_s)
        self._load()

    def reset(self) -> None:
        self.p_error = [0.0] * self.n  # filtered, W
        self.p_total = [0.0] * self.n
        self.guard_hits = [0] * self.n

    def save(self) -> tuple[list[float], list[float], list[int]]:
        """The observers' state now (filtered powers, guard counts), for :meth:`restore`."""
        return self.p_error.copy(), self.p_total.copy(), self.guard_hits.copy()

    def restore(self, saved: tuple[list[float], list[float], list[int]]) -> None:
        """Back to ``saved`` (of :meth:`save`), whose lists the bank takes over: restore once."""
        self.p_error, self.p_total, self.guard_hits = saved

    def step(self, zdot: Sequence[float], zdot_meas: Sequence[float], force_meas: Sequence[float],
             force_ad: Sequence[float]) -> tuple[list[float], list[float]]:
        """``(Fd, F'ad)`` per axis for this step (:meth:`PassivityController.step` on each)."""
        pe_all, pt_all, hits = self.p_error, self.p_total, self.guard_hits
        fds: list[float] = []
        fads: list[float] = []
        for j, (a, b, enabled, gd, floor, ratio_max, force_max) in enumerate(self._params):
            v, f = zdot[j], force_meas[j]
            p_exp = zdot_meas[j] * f
            p_num = v * force_ad[j]
            pe = pe_all[j] = a * pe_all[j] + b * (p_exp - p_num)
            pt = pt_all[j] = a * pt_all[j] + b * (p_exp + p_num)
            fd = 0.0
            if enabled and pe > 0.0:
                denom = abs(pt)
                if denom < floor:
                    denom = floor
                    hits[j] += 1
                ratio = pe / denom if denom > 0.0 else math.inf
                if ratio > ratio_max:
                    ratio = ratio_max
                    hits[j] += 1
                fd = gd * ratio * v
                if fd > force_max:
                    fd = force_max
                elif fd < -force_max:
                    fd = -force_max
                if fd != fd:  # 0 * inf when unguarded and at rest
                    fd = 0.0
            fds.append(fd)
            fads.append(f + fd)
        return fds, fads


class BankAxis:
    """One axis of a :class:`PassivityBank` where a single controller is expected (its T_LP)."""

    def __init__(self, bank: PassivityBank, j: int):
        self.bank, self.j = bank, j

    @property
    def t_lp_s(self) -> float:
        return self.bank.controllers[self.j].t_lp_s

    def set_time_constant(self, t_lp_s: float) -> None:
        self.bank.set_time_constant(self.j, t_lp_s)
