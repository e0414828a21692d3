"""``rthshil bench nonlinearity``: the time to score one 8192-sample record of the simulated frame."""

from __future__ import annotations

import statistics
import time

from ..analysis import frame
from ..analysis.nonlinearity import Settings, score


def run(repeat: int = 3, settings: Settings = Settings(), states: tuple[str, ...] = ("baseline", "bumper gap 0.05 mm"),
        channel: str = "acc_3") -> dict:
    """Score a linear and a strongly nonlinear record ``repeat`` times each; wall seconds per record."""
    by_name = {s.name: s for s in frame.STATES}
    rows = []
    for name in states:
        t0 = time.perf_counter()
        data = frame.simulate(by_name[name])
        simulate_s = time.perf_counter() - t0
        times, result = [], None
        for _ in range(repeat):
            t0 = time.perf_counter()
            result = score(data[channel], data["force"], settings)
            times.append(time.perf_counter() - t0)
        rows.append({"state": name, "samples": int(len(data[channel])), "simulate_s": simulate_s,
                     "score_s_min": min(times), "score_s_median": statistics.median(times),
                     "score_s_per_network": min(times) / len(settings.seeds), "grad_std": result.grad_std})
    return {"benchmark": "score one 8192-sample frame record (top-floor acceleration, force input)",
            "lags": settings.lags, "seeds": len(settings.seeds), "hidden": settings.hidden, "repeat": repeat,
            "records": rows, "score_s_per_record": statistics.mean(r["score_s_min"] for r in rows)}
