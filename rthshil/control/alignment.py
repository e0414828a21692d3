"""The measurement-side delay, estimated from a trial, and the tracking error re-aligned by it (pure).

Kist et al. explain the early contact of their Fig. 4b: ``e_track = z - z'meas`` contains the
*post-processing* (measurement-side) delay, which the specimen and the force sensor do not see.
ILC that drives ``e_track`` to zero makes the robot lead the numerical substructure by that
delay, so the specimen meets the ground early. "Delay-aware ILC" learns on

    e_aligned(t_k) = z(t_k) - z'meas(t_k + tau_post)        (z'meas linear between cycles, held at the end)

which is the error at the robot itself. ``tau_post`` is given (``ilc.align = "fixed"``) or
estimated from the trial (``"estimate"``) by :func:`estimate_measurement_delay`: while the
specimen is in contact its force is an affine function of the interface position (the spring
on a lower mass that the stiff ground holds still, ``F = k (z - L) + d z'``), and the force
sensor sees that position at once; so the lag by which ``z'meas`` must be advanced to make the
force the best affine function of it (least squares, on a 1 ms grid) is the measurement-side
delay. No parameter of the specimen is needed. A damper in the specimen leads the force by
about d/k (1.2 ms for Table 1's specimen, none for Table 2's), which the estimate then falls
short by; a free rate term in the fit would not cure that, since a shift of a smooth signal is
itself almost a rate term.

:func:`contact_onset` finds when contact starts from a force record alone: the first instant from
which the force stays off the static force ``m_exp g`` by more than a quarter of it for 20 ms
(the specimen ringing on its spring in free flight swings both ways within 10 ms and is not
taken for contact). Applied alike to the reference solution's force and to a trial's F', the
difference is the contact-onset error.
"""

from __future__ import annotations

import numpy as np


def best_lag(lags: np.ndarray, residuals, coarse_every: int = 4) -> int:
    """The index in ``lags`` (equally spaced) with the least ``residuals(candidates)``: every
    ``coarse_every``-th lag first, then every lag within that spacing of the coarse best. The
    fits are done for a handful of lags, not all of them: a few ms at the end of a trial."""
    coarse = np.arange(0, len(lags), coarse_every)
    c = coarse[int(np.argmin(residuals(lags[coarse])))]
    fine = np.arange(max(0, c - coarse_every), min(len(lags), c + coarse_every + 1))
    return int(fine[int(np.argmin(residuals(lags[fine])))])


ONSET_FRACTION = 0.25
ONSET_HOLD_S = 0.02
# the samples the delay is estimated on: the force off its static value by this share of its
# largest excursion (deep in contact, far above free-flight ringing and noise)
CONTACT_SHARE = 0.2


def contact_onset(t: np.ndarray, force: np.ndarray, static_force_n: float, fraction: float = ONSET_FRACTION,
                  hold_s: float = ONSET_HOLD_S) -> float | None:
    """The first time (s) from which ``force - static_force_n`` stays beyond
    ``fraction * |static_force_n|`` on one side for ``hold_s``, or None."""
    t, f = np.asarray(t, dtype=float), np.asarray(force, dtype=float) - static_force_n
    n = min(len(t), len(f))
    if n < 2:
        return None
    t, f = t[:n], f[:n]
    thr = fraction * abs(static_force_n)
    w = max(1, int(round(hold_s / (t[1] - t[0]))))
    above, below = f > thr, f < -thr
    best = None
    for mask in (above, below):
        run = np.convolve(mask.astype(np.int32), np.ones(w, dtype=np.int32), mode="valid")  # run[i]: mask[i:i+w]
        hit = np.flatnonzero(run == w)
        if hit.size and (best is None or hit[0] < best):
            best = int(hit[0])
    return None if best is None else float(t[best])


def delayed(t_cycle: np.ndarray, z_meas: np.ndarray, t: np.ndarray) -> np.ndarray:
    """z'meas at the instants ``t`` (linear between cycles, held beyond the ends)."""
    return np.interp(t, t_cycle, z_meas)


def aligned_error(t_cycle: np.ndarray, z_cycle: np.ndarray, z_meas: np.ndarray, delay_s: float) -> np.ndarray:
    """``z(t_k) - z'meas(t_k + delay_s)`` for each command instant."""
    t = np.asarray(t_cycle, dtype=float)
    return np.asarray(z_cycle, dtype=float) - delayed(t, z_meas, t + delay_s)


def estimate_measurement_delay(t_step: np.ndarray, force: np.ndarray, t_cycle: np.ndarray, z_meas: np.ndarray,
                               static_force_n: float, max_lag_s: float = 0.1, dt: float = 0.001,
                               min_samples: int = 50) -> float | None:
    """The lag (s, a whole number of ``dt``) that makes ``force(t)`` the best affine function of
    ``z'meas(t + lag)`` over the samples in contact (force off its static value by more than
    :data:`CONTACT_SHARE` of its largest excursion, and by :data:`ONSET_FRACTION` of itself);
    None without enough contact samples."""
    t_step, f = np.asarray(t_step, dtype=float), np.asarray(force, dtype=float)
    n = min(len(t_step), len(f))
    t_step, f = t_step[:n], f[:n]
    ok = np.isfinite(f)
    dev = np.abs(np.where(ok, f, static_force_n) - static_force_n)
    contact = ok & (dev > CONTACT_SHARE * dev.max()) & (dev > ONSET_FRACTION * abs(static_force_n))
    lags = np.arange(0, round(max_lag_s / dt) + 1) * dt
    # one window for every lag (the contact samples that every lag can still see), and the
    # affine fit of each lag in closed form: residual = var(f) - cov(x, f)^2 / var(x)
    sel = contact & (t_step + lags[-1] <= float(t_cycle[-1]))
    if sel.sum() < min_samples:
        return None
    ts, fc = t_step[sel], f[sel] - f[sel].mean()

    def residuals(candidates: np.ndarray) -> np.ndarray:
        x = np.interp(ts[None, :] + candidates[:, None], t_cycle, z_meas)  # (lags, samples)
        xc = x - x.mean(axis=1, keepdims=True)
        var_x = np.einsum("ij,ij->i", xc, xc)
        cov = xc @ fc
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(var_x > 0, fc @ fc - cov * cov / var_x, np.inf)

    return float(lags[best_lag(lags, residuals)])


def learning_error(rec, align: str, fixed_delay_s: float, estimates: list[float], static_force_n: float,
                   dt: float) -> tuple[np.ndarray, float | None]:
    """What Eq. 1 learns from in a trial record (:class:`~rthshil.control.record.TrialRecord`):
    ``e_track`` (``align = "none"``), or the error re-aligned by the measurement-side delay, given
    (``"fixed"``) or estimated from this trial's force and kept in ``estimates`` (``"estimate"``:
    their mean). Returns the error and the delay used (s; None when not aligned)."""
    if align == "none":
        return rec.filled(rec.e_track), None
    z_meas = rec.filled(rec.z_meas)
    if align == "estimate":
        est = estimate_measurement_delay(rec.t_step, rec.force_meas, rec.t_cycle, z_meas, static_force_n, dt=dt)
        if est is not None:
            estimates.append(est)
        delay = float(np.mean(estimates)) if estimates else 0.0
    else:
        delay = fixed_delay_s
    return aligned_error(rec.t_cycle, rec.z_cycle, z_meas, delay), delay
