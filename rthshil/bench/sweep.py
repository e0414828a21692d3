"""``rthshil bench sweep``: the grid runner's throughput with 1 and with 2 local workers."""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..studies.sweep import Grid, run_sweep


def bench(points: int = 12, trials: int = 5, folder: str | Path | None = None) -> dict:
    """Throughput of one grid with 1 worker and with 2 (fresh folders, so nothing is skipped)."""
    import tempfile

    values = [round(1.0 + 0.5 * i, 3) for i in range(points)]
    grid = Grid("kist-table1", trials, ("second-order",), (10.0,), {"ilc.q_cut_hz": tuple(values)}, "bench")
    runs = {}
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        for workers in (1, 2):
            t0 = time.perf_counter()
            summary = run_sweep(grid, Path(tmp) / f"w{workers}", workers)
            runs[workers] = {"wall_s": time.perf_counter() - t0, "points": summary["run"],
                             "points_per_s": summary["run"] / (time.perf_counter() - t0)}
    ratio = runs[2]["points_per_s"] / runs[1]["points_per_s"]
    return {"benchmark": f"rthshil sweep: {points} campaigns of {trials} trials, 1 vs 2 local workers",
            "one_worker": runs[1], "two_workers": runs[2], "speed_up": ratio, "target_speed_up": 1.7,
            "pass": ratio >= 1.7, "cpu_count": os.cpu_count()}

