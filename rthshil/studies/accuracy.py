"""Accuracy studies behind the choice of integrators and step sizes (``rthshil accuracy``).

* Integrators: the numerical substructure alone, driven by the reference interface force
  sampled and held at 1 kHz (as in the hybrid loop), integrated by every method. Each is
  compared with ``exact`` (exact for held force and linearly interpolated base motion) and
  with the monolithic reference.
* Specimen sub-steps: the specimen driven by the reference interface motion, for 1, 2, 4,
  ... RK4 sub-steps per 1 ms step during contact, against a solution with 256 sub-steps.
"""

from __future__ import annotations

import numpy as np

from ..model.integrators import METHODS
from ..model.reference import ReferenceSolution, reference_solution
from ..model.scenario import Scenario
from ..model.specimen import Specimen
from ..model.substructure import NumericalSubstructure


def integrator_study(scenario: Scenario, ref: ReferenceSolution) -> list[dict]:
    runs: dict[str, np.ndarray] = {}
    for method in METHODS:
        num = NumericalSubstructure(scenario, method)
        z = np.empty(scenario.trial_steps + 1)
        z[0] = num.z
        for i in range(scenario.trial_steps):
            num.step(float(ref.force[i]))
            z[i + 1] = num.z
        runs[method] = z
    return [
        {
            "method": m,
            "max_abs_vs_exact_m": float(np.max(np.abs(z - runs["exact"]))),
            "max_abs_vs_reference_m": float(np.max(np.abs(z - ref.z))),
        }
        for m, z in runs.items()
    ]


def specimen_substep_study(scenario: Scenario, ref: ReferenceSolution,
                           substeps: tuple[int, ...] = (1, 2, 4, 8, 16, 32, 64)) -> list[dict]:
    def drive(n: int) -> tuple[np.ndarray, np.ndarray]:
        sp = Specimen(scenario, substeps=n)
        f = np.empty(len(ref.t))
        y = np.empty(len(ref.t))
        f[0], y[0] = sp.force, sp.y
        dt = scenario.solver.dt_s
        for i in range(1, len(ref.t)):
            f[i] = sp.step(dt, float(ref.z[i]), float(ref.zdot[i]))
            y[i] = sp.y
        return f, y

    f_fine, y_fine = drive(256)
    out = []
    for n in substeps:
        f, y = drive(n)
        out.append({
            "substeps": n,
            "substep_ms": scenario.solver.dt_s * 1e3 / n,
            "max_abs_force_error_n": float(np.max(np.abs(f - f_fine))),
            "rms_force_error_n": float(np.sqrt(np.mean((f - f_fine) ** 2))),
            "max_abs_height_error_m": float(np.max(np.abs(y - y_fine))),
            "max_abs_vs_reference_force_n": float(np.max(np.abs(f - ref.force))),
        })
    return out


def accuracy_report(scenario: Scenario) -> dict:
    ref = reference_solution(scenario)
    return {
        "scenario": scenario.name,
        "dt_s": scenario.solver.dt_s,
        "integrators": integrator_study(scenario, ref),
        "specimen_substeps": specimen_substep_study(scenario, ref),
        "chosen_substeps": scenario.solver.specimen_substeps,
    }
