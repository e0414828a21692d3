"""``rthshil bench opensees``: the cost of one 1 kHz step of OpenSees substructures.

Shear buildings of n storeys (:func:`rthshil.opensees.shear_building_script`), linear and
nonlinear (bilinear Steel01 storey springs yielding at 1.05 times the static force of the
first storey, so that the excitation yields it), with Newmark's average acceleration; the median
of ``repeat`` blocks of ``steps`` steps of :class:`~rthshil.opensees.OpenSeesSubstructure`
(the update of the interface force, ``analyze(1, dt)``, the interface's displacement and
velocity): what one 1 ms step of the hybrid loop pays for the substructure.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from ..model.opensees import OpenSeesSubstructure, write_opensees_model
from ..model.scenario import load_scenario
from .substructure import BUDGET_US, time_steps


def run(sizes: tuple[int, ...] = (10, 100, 1000), steps: int = 1000, repeat: int = 3) -> dict:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            for kind in ("linear", "nonlinear"):
                base = load_scenario("kist-table1")
                static = n * 9.6187 * base.g + base.static_interface_force_n
                kwargs = {"yield_force_n": 1.05 * static} if kind == "nonlinear" else {}
                path = write_opensees_model(n, Path(tmp) / f"{kind}{n}", f"{kind}-{n}", **kwargs)
                sc = load_scenario(path)
                t0 = time.perf_counter()
                num = OpenSeesSubstructure(sc)
                setup = time.perf_counter() - t0
                us = time_steps(num, base.static_interface_force_n + 1.0, steps, repeat)
                rows.append({"storeys": n, "model": kind, "integrator": sc.numerical.opensees.integrator,
                             "algorithm": sc.numerical.opensees.algorithm, "us_per_step": round(us, 1),
                             "share_of_1ms_budget": round(us / BUDGET_US, 3), "fits_1ms": us < 0.5 * BUDGET_US,
                             "setup_s": round(setup, 3), "converged": num.failed is None})
    return {"benchmark": "OpenSees substructure step (openseespy), n-storey shear building",
            "steps_per_block": steps, "blocks": repeat, "results": rows,
            "fits_1ms_means": "at most half the 1 ms budget (the rest: NPC, ILC, the link)"}
