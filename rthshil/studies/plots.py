"""Figures of the paper reproduced from virtual runs (needs the ``plot`` extra: matplotlib)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..base.figures import pyplot, save
from ..model.reference import ReferenceSolution
from .virtual import CampaignResult


def fig4(result: CampaignResult, ref: ReferenceSolution, path: Path) -> Path:
    """Fig. 4: interface displacement and force, trial 1 and the last, against the reference."""
    plt = pyplot()
    fig, (ax_z, ax_f) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    last = len(result.trials)
    for rec, label, style in ((result.first, "trial 1", "--"), (result.last, f"trial {last}", "-")):
        c, n = rec.cycles_done, rec.steps_done
        ax_z.plot(rec.t_cycle[:c], rec.z_meas[:c] * 1e3, style, lw=1.0, label=f"z'meas, {label}")
        ax_f.plot(rec.t_step[:n], rec.force_ad[:n], style, lw=1.0, label=f"F'ad, {label}")
    ax_z.plot(ref.t, ref.z * 1e3, "k:", lw=1.2, label="z ref")
    ax_f.plot(ref.t, ref.force, "k:", lw=1.2, label="F ref")
    ax_z.set_ylabel("interface displacement (mm)")
    ax_f.set_ylabel("interface force (N)")
    ax_f.set_xlabel("time (s)")
    tau = result.transfer.pre_delay_s * 1e3
    ax_z.set_title(f"{result.scenario}, {result.transfer.actuator}, tau = {tau:g} ms each side")
    for ax in (ax_z, ax_f):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return save(fig, path, dpi=120)


def fig5b(results: Sequence[tuple[str, CampaignResult]], path: Path) -> Path:
    """Fig. 5b: relative RMS tracking error per trial, one line per delay (or setting)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, res in results:
        trials = [t.trial for t in res.trials]
        ax.semilogy(trials, [t.e_rms_rel for t in res.trials], "o-", ms=3, label=label)
    ax.set_xlabel("trial")
    ax.set_ylabel("e_rms_rel = RMS(e_track) / max|z|")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return save(fig, path, dpi=120)


def tracking_error(results: Sequence[tuple[str, CampaignResult]], path: Path) -> Path:
    """Fig. 5a/6a: tracking error over time in trial 1 and the last, per run."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, res in results:
        for ax, rec in zip(axes, (res.first, res.last)):
            c = rec.cycles_done
            ax.plot(rec.t_cycle[:c], np.asarray(rec.e_track[:c]) * 1e3, lw=0.8, label=label)
    axes[0].set_title("trial 1")
    axes[1].set_title("last trial")
    for ax in axes:
        ax.set_ylabel("e_track (mm)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("time (s)")
    return save(fig, path, dpi=120)


def latency_trace(result: dict, path: Path) -> Path:
    """The latency benchmark: commanded versus measured motion per axis (the first 3 s after the fade-in)."""
    plt = pyplot()
    t, c, m = result["t"], result["command"], result["measured"]
    t_start = t[0] + 1.5
    sel = (t >= t_start) & (t <= t_start + 3.0)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, "XYZ")):
        ax.plot(t[sel], c[sel, i], "-", lw=1.0, label="commanded")
        ax.plot(t[sel], m[sel, i], "--", lw=1.0, label="measured (RIst)")
        info = result["axes"].get(name)
        ax.set_ylabel(f"{name} (mm)")
        if info:
            ax.set_title(f"{name}: delay {info['delay_ms']:.2f} ms, gain {info['gain']:.3f}", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("robot time (s)")
    fig.suptitle(f"total delay {result['estimated_delay_ms']:.2f} ms")
    return save(fig, path, dpi=120)


def campaign_figures(results: Sequence[tuple[str, CampaignResult]], folder: str | Path, prefix: str = "",
                     figure: str = "fig5") -> list[str]:
    """Fig. 4 of the first campaign, and the convergence and tracking error of all, into
    ``folder``: ``fig4_interface.png``, ``{figure}b_convergence.png``, ``{figure}a_tracking_error.png``
    (``figure`` "fig6" when actuators are compared; ``prefix`` e.g. "loopback_")."""
    d = Path(folder)
    _, first = results[0]
    names = (("fig4_interface.png", f"{figure}b_convergence.png", f"{figure}a_tracking_error.png") if not prefix
             else (f"{prefix}fig4_interface.png", f"{prefix}convergence.png", f"{prefix}tracking_error.png"))
    return [str(fig4(first, first.reference, d / names[0])), str(fig5b(results, d / names[1])),
            str(tracking_error(results, d / names[2]))]
