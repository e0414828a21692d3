"""An ILC that tunes itself from the first trial and keeps itself convergent (``ilc.tuning = "auto"``,
``--ilc auto``; pure).

Eq. 1 in the frequency domain: ``E_{j+1} = Q [1 - Lp L T] E_j``, with ``T`` the map from the ILC's
correction dILC to the error it learns on, and ``L`` the learning function (``e^{i 2 pi f lead}``
for a phase lead). Monotonic convergence needs ``|Q (1 - Lp L T)| < 1`` at every frequency.
After the first trial it can learn from, :class:`AutoTuner` does:

1. **Identify** (:func:`identify`), from that trial alone:

   * the transfer system from zad to z'meas as a gain and a delay, ``G e^{-i 2 pi f tau}``
     (:func:`estimate_delay`: the lag that best aligns z'meas with zad, 1 ms grid);
   * the measurement-side delay ``tau_post`` (:func:`rthshil.control.alignment.estimate_measurement_delay`:
     the lag that makes the force an affine function of z'meas while in contact) and, from
     the same fit, the specimen's contact stiffness; no contact in the trial: no alignment;

2. **Design**: Eq. 1 learns on the error at the robot itself (z - z'meas advanced by
   ``tau_post``, :mod:`rthshil.control.alignment`: "the error that matters"), with a phase lead of
   the whole identified delay ``tau``, ``Lp = auto_lp / G``, and the NPC's power filter at least
   ``2 tau_post`` (Eq. 2 compares powers the measurement delay shifts by ``tau_post``; shorter
   than that, it takes the shift for energy the transfer system makes). The cut-off of the
   zero-phase Butterworth Q is the largest in 0.25 Hz steps up to ``auto_max_cut_hz`` for which
   ``max_f |Q (1 - Lp L T)| <= 1 - auto_margin``, ``T`` the hybrid loop's own map
   (:func:`loop_transfer`): the identified robot, the P controller beside ILC, and the numerical
   substructure's interface receptance (from its matrices, once, before the first trial) coupled
   to the specimen, in contact (the contact stiffness) and in free flight (its mass on its
   spring). It is the coupled mode of the two substructures that bounds Q: there ``T`` peaks
   (2 x at 6.9 Hz on Kist et al.'s Table 2) and turns its phase faster than any lead follows. A numerical
   substructure without matrices (OpenSees) leaves the robot alone in ``T``. If no cut-off passes,
   Lp is halved.

3. **Watch**: a trial whose error is more than ``auto_growth`` times the best so far is not
   learned from, and the same correction runs again: near the fastest cut-off, disturbances
   that do not repeat from trial to trial (the controller's jitter, the sensor's noise) make
   single trials 1.4 x the best on the KR C4 model, and learning from one of them makes the
   experiment worse. Twice in a row is growth: the learned correction rolls back to the one
   that gave the best trial, and learning stops (every further trial runs that correction).
   Lowering the cut-off instead, as a first version did, filters out the very content the
   correction learned near the coupled mode: on ``kist-table2-experiment`` each lowering made
   the force against the reference worse (0.51 N to 0.9 N). Trials in which a compensator
   beside ILC was still identifying are not compared (their transfer system is not the one
   that follows).

Every decision is kept in :attr:`AutoTuner.decisions` (trial, reason, cut-off, Lp, lead, delays,
and what was identified), which the run's JSON holds as ``ilc_decisions``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..model.linear import LinearModel
from ..model.settings import IlcSettings
from .alignment import CONTACT_SHARE, ONSET_FRACTION, best_lag, estimate_measurement_delay
from .record import TrialRecord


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


def q_gain(f: np.ndarray, fc: float, order: int) -> np.ndarray:
    """|Q(f)| of the zero-phase Butterworth low-pass (forward and back): ``1 / (1 + (f/fc)^(2n))``."""
    return 1.0 / (1.0 + (f / fc) ** (2 * order))


def loop_criteria(cuts: np.ndarray, order: int, lp: float, lead_s: float, transfers: list[np.ndarray],
                  f: np.ndarray) -> np.ndarray:
    """``max_f max_T |Q(f) (1 - Lp e^{i 2 pi f lead} T(f))|`` for each cut-off in ``cuts``."""
    learn = lp * np.exp(2j * np.pi * f * lead_s)
    bracket = np.max([np.abs(1.0 - learn * T) for T in transfers], axis=0)
    return np.max(q_gain(f[None, :], cuts[:, None], order) * bracket[None, :], axis=1)


def interface_receptance(model: LinearModel, f: np.ndarray) -> np.ndarray:
    """``N(f)``: the numerical substructure's interface displacement per unit of a force pushing it
    up, ``e_i^T (K - w^2 M + i w C)^-1 e_i`` (complex, m/N), for each frequency (Hz)."""
    e = model.selector
    out = np.empty(len(f), dtype=complex)
    if model.is_sparse:
        from scipy import sparse
        from scipy.sparse.linalg import spsolve

        k, m, c = (sparse.csc_matrix(x, dtype=complex) for x in (model.stiffness, model.mass, model.damping))
        for i, fi in enumerate(f):
            w = 2 * np.pi * fi
            out[i] = np.asarray(spsolve((k - w * w * m + 1j * w * c).tocsc(), e.astype(complex)))[model.interface_dof]
        return out
    for i, fi in enumerate(f):
        w = 2 * np.pi * fi
        out[i] = np.linalg.solve(model.stiffness - w * w * model.mass + 1j * w * model.damping, e)[model.interface_dof]
    return out


@dataclass(frozen=True)
class Identified:
    """What one trial says about the loop it ran in (SI)."""

    delay_s: float  # zad -> z'meas: both delays and the robot's lag
    gain: float
    measurement_delay_s: float | None  # z'meas behind the robot; None: no contact to tell it by
    contact_stiffness_n_per_m: float | None  # F' against the robot's position, in contact


def identify(rec: TrialRecord, static_force_n: float, dt: float) -> Identified:
    """:class:`Identified` from one trial's record (every cycle done)."""
    c = rec.cycles_done
    t = rec.t_cycle[:c]
    z_meas = rec.filled(rec.z_meas)
    tau, gain = estimate_delay(t, rec.filled(rec.z_command), z_meas, dt)
    n = rec.steps_done
    t_step, force = rec.t_step[:n], rec.force_meas[:n]
    post = estimate_measurement_delay(t_step, force, t, z_meas, static_force_n, dt=dt)
    stiffness = None
    if post is not None:  # the affine fit that found the delay, its slope
        dev = np.abs(force - static_force_n)
        contact = (dev > CONTACT_SHARE * dev.max()) & (dev > ONSET_FRACTION * abs(static_force_n))
        x = np.interp(t_step[contact] + post, t, z_meas)
        if x.size > 2 and np.ptp(x) > 0:
            stiffness = float(abs(np.polyfit(x, force[contact], 1)[0]))
    return Identified(tau, gain, post, stiffness)


def loop_transfer(f: np.ndarray, ident: Identified, kp: float, receptance: np.ndarray | None,
                  specimen_mass_kg: float, specimen_stiffness_n_per_m: float) -> dict[str, np.ndarray]:
    """``T(f)``: the change of the error Eq. 1 learns on per unit of dILC, made negative (so that
    a perfect loop has ``T = 1``), for the loop as identified.

    ``x = A (z + dILC + Kp (z - D x))`` is the robot (``A = G e^{-s tau_a}``, ``tau_a = tau - tau_post``;
    ``D = e^{-s tau_post}`` the measurement), ``z = -N F`` the numerical substructure (its
    receptance), ``F = k(s) x`` the specimen: its contact stiffness in contact, its mass on its
    spring in free flight (``k m s^2 / (m s^2 + k)``). The error at the robot is ``z - x``, so
    ``T = (1 + N k) A / (1 + Kp A D + (1 + Kp) A N k)``. Without a receptance the robot alone:
    ``T = A / (1 + Kp A D)``.

    The NPC is not in ``T``: Eq. 2 damps only while the transfer system makes energy, which a
    linear damper does not describe. Modelled as one (its least-squares damping in contact,
    52 N s/m in trial 1 of ``kist-table2-experiment``), it makes the coupled model unstable
    (``|T|`` 45 at the coupled mode) in a loop that ran stably, and the design then halves the
    cut-off to no purpose.
    """
    s = 2j * np.pi * f
    post = ident.measurement_delay_s or 0.0
    a = ident.gain * np.exp(-s * max(0.0, ident.delay_s - post))
    d = np.exp(-s * post)
    if receptance is None:
        return {"robot": a / (1.0 + kp * a * d)}
    k = ident.contact_stiffness_n_per_m or specimen_stiffness_n_per_m
    m = specimen_mass_kg
    regimes = {"free flight": k * m * s * s / (m * s * s + k)}
    if ident.measurement_delay_s is not None:  # the trial was in contact
        regimes["contact"] = np.full_like(s, k)
    n = receptance
    return {name: (1.0 + n * kk) * a / (1.0 + kp * a * d + (1.0 + kp) * a * n * kk) for name, kk in regimes.items()}


class AutoTuner:
    """Identifies, designs and watches (module docstring); the hybrid loop applies its choices."""

    def __init__(self, settings: IlcSettings, period_s: float, kp: float = 0.0,
                 receptance: np.ndarray | None = None, specimen_mass_kg: float = 0.1,
                 specimen_stiffness_n_per_m: float = 1e4, npc_t_lp_s: float = 0.01):
        self.lp = settings.lp
        self.order = settings.q_order
        self.period = period_s
        self.max_cut = settings.auto_max_cut_hz
        self.margin = settings.auto_margin
        self.growth = settings.auto_growth
        self.target_lp = settings.auto_lp
        self.kp = kp
        self.receptance = receptance  # N at frequencies(): the numerical substructure's, computed once
        self.specimen = (specimen_mass_kg, specimen_stiffness_n_per_m)
        self.npc_t_lp_s = npc_t_lp_s
        self.fc: float | None = None
        self.lead_s = settings.lead_s
        self.align = settings.align
        self.identified: Identified | None = None
        self.best_e = math.inf
        self.best_trial: int | None = None
        self.best_delta: np.ndarray | None = None
        self.decisions: list[dict] = []
        self.frozen = False  # rolled back: the best correction is kept, nothing more is learned
        self._suspect: int | None = None  # a trial that grew once, run again

    @property
    def delay_s(self) -> float | None:
        return None if self.identified is None else self.identified.delay_s

    @property
    def gain(self) -> float | None:
        return None if self.identified is None else self.identified.gain

    def _note(self, trial: int, reason: str, **extra) -> None:
        self.decisions.append({"trial": trial, "reason": reason, "q_cut_hz": self.fc, "lp": self.lp,
                               "lead_ms": self.lead_s * 1e3, "align": self.align,
                               "delay_ms": None if self.delay_s is None else self.delay_s * 1e3, **extra})

    def frequencies(self) -> np.ndarray:
        """The frequencies the design looks at (Hz): up to four times the highest cut-off, where
        the low-pass Q has fallen below 1/256 (or Nyquist)."""
        return np.linspace(0.05, min(0.5 / self.period, 4.0 * self.max_cut), 800)

    def design(self, trial: int, ident: Identified) -> None:
        """Choose alignment, lead, Lp, the NPC's filter and the cut-off from what a trial showed."""
        self.identified = ident
        self.align = "estimate" if ident.measurement_delay_s is not None else "none"
        self.lead_s = round(ident.delay_s / self.period) * self.period
        self.lp = self.target_lp / ident.gain if ident.gain > 0 else self.target_lp
        if ident.measurement_delay_s is not None:
            self.npc_t_lp_s = max(self.npc_t_lp_s, 2.0 * ident.measurement_delay_s)
        f = self.frequencies()
        transfers = list(loop_transfer(f, ident, self.kp, self.receptance, *self.specimen).values())
        nyquist = 0.5 / self.period
        cuts = np.arange(0.25, min(self.max_cut, nyquist * 0.9) + 1e-9, 0.25)
        limit = 1.0 - self.margin
        while True:
            values = loop_criteria(cuts, self.order, self.lp, self.lead_s, transfers, f)
            ok = cuts[values <= limit]
            if ok.size or self.lp < 1e-3:
                break
            self.lp *= 0.5
        self.fc = float(ok.max()) if ok.size else 0.25
        value = float(loop_criteria(np.array([self.fc]), self.order, self.lp, self.lead_s, transfers, f)[0])
        self._note(trial, "identified", gain=ident.gain, criterion=value, npc_t_lp_ms=self.npc_t_lp_s * 1e3,
                   identified={k: v for k, v in asdict(ident).items()})

    def after_trial(self, trial: int, e_rms: float, delta_used: np.ndarray) -> str:
        """What to do with the trial just ended: ``"learn"``; ``"hold"`` (not learned from: run
        the same correction again); or ``"roll-back"`` (then :attr:`best_delta` is the correction
        to go back to, and learning stops)."""
        if self.frozen:
            return "hold"
        grew = self.best_trial is not None and e_rms > self.growth * self.best_e
        if not grew:
            self._suspect = None
            if e_rms < self.best_e:
                self.best_e, self.best_trial, self.best_delta = e_rms, trial, delta_used.copy()
            return "learn"
        if self._suspect is None:  # once may be a disturbance that does not repeat: run it again
            self._suspect = trial
            self._note(trial, f"error {e_rms:.3g} above {self.growth:g} x the best {self.best_e:.3g} "
                              f"(trial {self.best_trial}): not learned from, the same correction again")
            return "hold"
        self.frozen = True
        self._note(trial, f"error {e_rms:.3g} above {self.growth:g} x the best {self.best_e:.3g} "
                          f"(trial {self.best_trial}) twice in a row: rolled back to that trial's correction, "
                          "learning stopped", rolled_back_to_trial=self.best_trial)
        return "roll-back"


def apply_design(tuner: AutoTuner, ilc, npc) -> None:
    """The design the tuner just made, applied to the axis' ILC (its Q's cut-off, Lp, lead) and
    NPC (its filter's time constant)."""
    assert tuner.fc is not None
    ilc.set_cut(tuner.fc)
    ilc.lp, ilc.lead_s = tuner.lp, tuner.lead_s
    if tuner.npc_t_lp_s != npc.t_lp_s:
        npc.set_time_constant(tuner.npc_t_lp_s)


def judge_trial(tuner: AutoTuner, ilc, trial: int, e_rms: float, delta_used: np.ndarray, comparable: bool) -> bool:
    """The tuner's verdict on a trial (:meth:`AutoTuner.after_trial`; a trial that is not
    comparable, e.g. while a compensator settles, is learned from); a roll-back restores the best
    correction on ``ilc``. Returns whether Eq. 1 learns from it."""
    verdict = tuner.after_trial(trial, e_rms, delta_used) if comparable else "learn"
    if verdict == "roll-back":
        assert tuner.best_delta is not None and tuner.fc is not None
        ilc.delta = tuner.best_delta.copy()
        ilc.set_cut(tuner.fc)
        ilc.lp = tuner.lp
    return verdict == "learn"
