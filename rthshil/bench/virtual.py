"""``rthshil bench virtual``: a 20-trial virtual campaign in a fresh process, start-up included."""

from __future__ import annotations

import json
import subprocess
import sys
import time

from ..base.config import ConfigError

# the targets for a 20-trial campaign, start-up included: the cheap 1-D actuators 100x, the KR16
# 40x (issue 17); the Stewart platform and the IRB 120 keep the first plan's 20x
VIRTUAL_TARGETS = {"kr16": 40.0, "irb120": 20.0, "stewart": 20.0}


def run(scenario: str, actuator: str, delay_ms: float, trials: int, repeat: int) -> dict:
    """``repeat`` runs of ``rthshil virtual`` as its own process; the best is reported, all listed."""
    cmd = [sys.executable, "-m", "rthshil", "virtual", "--scenario", scenario, "--actuator", actuator,
           "--delay-ms", str(delay_ms), "--trials", str(trials), "--quiet", "--json", "-"]
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise ConfigError(f"the campaign failed: {proc.stderr.strip()[-400:]}")
        result = json.loads(proc.stdout)
        runs.append({"process_wall_s": wall, "in_process_wall_s": result["wall_s"],
                     "trials_wall_s": result["trials_wall_s"], "simulated_s": result["simulated_s"]})
    best = min(runs, key=lambda r: r["process_wall_s"])
    steps = round(best["simulated_s"] / 1e-3)
    target = VIRTUAL_TARGETS.get(actuator, 100.0)
    factor = best["simulated_s"] / best["process_wall_s"]
    return {
        "benchmark": "virtual campaign, one process, start-up included",
        "command": " ".join(cmd[1:]),
        "trials": trials,
        "simulated_s": best["simulated_s"],
        "process_wall_s": best["process_wall_s"],
        "realtime_factor": factor,
        "realtime_factor_excluding_startup": best["simulated_s"] / best["in_process_wall_s"],
        "realtime_factor_trials_only": best["simulated_s"] / best["trials_wall_s"],
        # where the time goes: the interpreter and imports before the command runs; the command's
        # set-up (scenario, reference cache, models, scipy.signal for the ILC's Q filter); the trials
        "startup_s": best["process_wall_s"] - best["in_process_wall_s"],
        "setup_s": best["in_process_wall_s"] - best["trials_wall_s"],
        "trials_s": best["trials_wall_s"],
        "us_per_step": best["trials_wall_s"] / steps * 1e6 if steps else None,
        "runs": runs,
        "target_realtime_factor": target,
        "target_met": factor >= target,
    }
