"""``rthshil nonlinearity --demo lanl-frame``: every state of the simulated frame, scored three ways."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy import stats

from . import baselines, frame
from .nonlinearity import Settings, histograms, score


def lanl_frame(settings: Settings = Settings(), plots: Path | None = None, states=frame.STATES,
               channel: str = "acc_3", progress=None) -> dict:
    records = {s.name: frame.simulate(s) for s in states}
    reference = records[states[0].name][channel]
    rows = []
    for st in states:
        d = records[st.name]
        t0 = time.perf_counter()
        sc = score(d[channel], d["force"], settings)
        elapsed = time.perf_counter() - t0
        row = {"name": st.name, "gap_mm": st.gap_mm, "grad_std": sc.grad_std, "grad_std_pooled": sc.grad_std_pooled,
               "validation_nmse": sc.validation_nmse, "score_seconds": elapsed,
               "max_modes": max(p["modes"] for p in sc.per_input),
               "mean_excess_kurtosis": float(np.mean([p["excess_kurtosis"] for p in sc.per_input])),
               "ar5_residual_ratio": baselines.ar_residual_ratio(d[channel], reference),
               "coherence_deficit": baselines.coherence_deficit(d["force"], d[channel], frame.FS, (20.0, 150.0)),
               "contact_fraction": float(d["contact_fraction"][0])}
        rows.append(row)
        if progress:
            progress(f"{st.name:28s} grad_std {sc.grad_std:.4f}  AR(5) residual x{row['ar5_residual_ratio']:.2f}  "
                     f"coherence deficit {row['coherence_deficit']:.3f}  ({elapsed:.1f} s)")
        if plots is not None:
            plots.mkdir(parents=True, exist_ok=True)
            histograms(sc, plots / f"gradients_{st.name.replace(' ', '_').replace('.', '')}.png", st.name)
    linear = [r for r in rows if r["gap_mm"] is None]
    bumper = [r for r in rows if r["gap_mm"] is not None]

    def separation(key: str) -> dict:
        lin_max = max(r[key] for r in linear)
        bump_min = min(r[key] for r in bumper)
        rho = stats.spearmanr([r["gap_mm"] for r in bumper], [r[key] for r in bumper])[0] if len(bumper) > 2 else None
        return {"linear_max": lin_max, "bumper_min": bump_min, "separates": bool(bump_min > lin_max),
                "spearman_gap_vs_score": None if rho is None else float(rho)}

    return {"demo": "lanl-frame", "channel": channel, "input": "force", "lags": settings.lags,
            "seeds": list(settings.seeds), "states": rows,
            "summary": {k: separation(k) for k in ("grad_std", "ar5_residual_ratio", "coherence_deficit")},
            "score_seconds_per_record": float(np.mean([r["score_seconds"] for r in rows]))}
