"""``rthshil bench substructure``: the numerical substructure's step for n-DOF shear buildings.

For each size and integrator: set-up (matrices, step map, stability check) and the cost of one
1 kHz step (us, the median of ``repeat`` blocks of ``steps`` steps), whether the step map is
sparse, its spectral radius (or growth rate). Then ``rthshil virtual --trials 1`` on the largest
model in a fresh process, the reference included: wall time and peak memory.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..model.integrators import METHODS
from ..model.matrix_files import write_model
from ..model.scenario import load_scenario
from ..model.shear_building import shear_building
from ..model.substructure import NumericalSubstructure

BUDGET_US = 1000.0  # the 1 kHz step


def time_steps(num, force_n: float, steps: int, repeat: int) -> float:
    """The median over ``repeat`` blocks of the cost (us) of one ``num.step(force_n)``, each
    block from ``num.reset()``: any substructure with ``reset``/``step`` (built-in, OpenSees)."""
    blocks = []
    for _ in range(repeat):
        num.reset()
        t0 = time.perf_counter()
        for _ in range(steps):
            num.step(force_n)
        blocks.append((time.perf_counter() - t0) / steps * 1e6)
    return float(np.median(blocks))


def run(dofs: tuple[int, ...] = (10, 500, 1000), steps: int = 1000, repeat: int = 3, virtual: bool = True) -> dict:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        for n in dofs:
            paths[n] = write_model(shear_building(n), Path(tmp) / f"c{n}", f"shear-building-{n}")
            sc = load_scenario(paths[n])
            for method in METHODS:
                t0 = time.perf_counter()
                num = NumericalSubstructure(replace(sc, solver=replace(sc.solver, integrator=method)))
                setup = time.perf_counter() - t0
                us = time_steps(num, 3.7, steps, repeat)
                rows.append({"dofs": n, "integrator": method, "us_per_step": round(us, 2),
                             "share_of_1ms_budget": round(us / BUDGET_US, 4), "setup_s": round(setup, 3),
                             "sparse_step": num.stepper.sparse, "spectral_radius": num.spectral_radius})
        out = {"benchmark": "numerical substructure step, n-storey shear building (rthshil model shear-building)",
               "steps_per_block": steps, "blocks": repeat, "results": rows,
               "target_us_per_step_at_1000_dof": 500.0,
               "pass": all(r["us_per_step"] <= 500.0 for r in rows if r["dofs"] >= 1000)}
        if virtual:
            n = max(dofs)
            cmd = [sys.executable, "-m", "rthshil", "virtual", "--trials", "1", "--scenario", str(paths[n]),
                   "--quiet", "--json", "-"]
            t0 = time.perf_counter()
            p = subprocess.run(cmd, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
            result = json.loads(p.stdout) if p.returncode == 0 else {}
            out["virtual_one_trial"] = {"dofs": n, "command": "rthshil virtual --trials 1 --scenario <the model>",
                                        "exit_code": p.returncode, "process_wall_s": round(wall, 2),
                                        "peak_rss_mb": round(peak_kb / 1024, 1),
                                        "e_rms_rel": (result.get("trials") or [{}])[0].get("e_rms_rel"),
                                        "target_s": 30.0}
            out["pass"] = out["pass"] and p.returncode == 0 and wall < 30.0
    return out
