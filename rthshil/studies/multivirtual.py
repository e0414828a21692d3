"""The offline virtual experiment of a multi-axis scenario (deterministic, faster than real time).

Per 1 kHz step the ideal sensor samples the specimen's force per axis and the plant
(:class:`~rthshil.transfer.multiplant.MultiAxisPlant`) advances; every command period the
post-delayed positions are the measurement of the loop
(:class:`~rthshil.control.multiaxis.MultiAxisLoop`), whose command enters the pre-delays. Every
trial starts from rest at the start, as the one-axis virtual experiment's.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..control.multiaxis import MultiAxisLoop
from ..control.multirecord import MultiAxisRecord
from ..model.multireference import MultiAxisReference, multi_axis_reference
from ..model.multiscenario import MultiAxisScenario
from ..model.specimen3d import make_multi_specimen
from ..transfer.actuators import LimitViolation
from ..transfer.multiplant import MultiAxisPlant
from ..transfer.settings import TransferSettings


def _per_axis(axes: tuple[str, ...], values) -> dict[str, float]:
    return {a: float(v) for a, v in zip(axes, values)}


def trial_figures(trial: int, rec: MultiAxisRecord, loop: MultiAxisLoop, learned: bool, reason: str | None,
                  reference: MultiAxisReference | None) -> dict:
    """One trial's figures: over all axes and per axis (SI: m, rad, N, N m)."""
    axes, c = rec.axes, rec.cycles_done
    completed = c == loop.cycles
    moved = rec.moved()
    stable = reason is None and completed and bool(np.all(np.isfinite(moved)))
    out = {"trial": trial, "e_rms_rel": rec.e_rms_rel(), "e_rms_rel_axes": rec.e_rms_rel_axes(),
           "e_max_axes": _per_axis(axes, rec.e_max()) if c else None,
           "npc_max_force_axes": _per_axis(axes, rec.npc_max_force()),
           "npc_energy_j_axes": _per_axis(axes, rec.npc_energy(loop.dt)),
           "max_abs_deviation_axes": _per_axis(axes, moved), "completed": completed, "learned": learned,
           "stable": stable, "reason": reason, "commands_clipped": rec.command_clipped,
           "nonfinite_measurements": rec.faults, "simulated_s": rec.steps_done * loop.dt}
    if reference is not None and c:
        idx = np.clip(np.arange(c) * rec.every, 0, max(rec.steps_done - 1, 0))
        f = reference.rms_against(rec.z_meas[:c], rec.force_ad[idx])
        out["z_meas_vs_ref_rms_axes"] = _per_axis(axes, f["z"])
        out["force_vs_ref_rms_axes"] = _per_axis(axes, f["force"])
    return out


@dataclass
class MultiAxisCampaign:
    scenario: str
    axes: tuple[str, ...]
    transfer: TransferSettings
    trials: list[dict]
    last: MultiAxisRecord
    simulated_s: float
    wall_s: float
    diverged: bool
    fault: str | None = None
    limit_violations: int = 0
    mimo: dict | None = None
    ilc_coupling: str = "decentralised"
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "axes": list(self.axes), "actuator": self.transfer.actuator,
                "pre_delay_ms": self.transfer.pre_delay_s * 1e3, "post_delay_ms": self.transfer.post_delay_s * 1e3,
                "ilc_coupling": self.ilc_coupling, "mimo": self.mimo, "trials": self.trials,
                "diverged": self.diverged, "fault": self.fault, "actuator_limit_violations": self.limit_violations,
                "simulated_s": self.simulated_s, "wall_s": self.wall_s, **self.extra}


class MultiAxisExperiment:
    """Trials of the multi-axis loop against the simulated plant."""

    def __init__(self, scenario: MultiAxisScenario, transfer: TransferSettings, divergence_limit: float = 0.05):
        self.scenario = scenario
        self.transfer = transfer
        self.loop = MultiAxisLoop(scenario)
        self.dt = scenario.solver.dt_s
        self.plant = MultiAxisPlant(transfer, self.dt, self.loop.z0, make_multi_specimen(scenario),
                                    scenario.solver.command_every)
        self.divergence_limit = divergence_limit
        self.fault: str | None = None

    def run_trial(self) -> tuple[MultiAxisRecord, str | None]:
        loop, plant, every = self.loop, self.plant, self.scenario.solver.command_every
        plant.reset()
        loop.start_trial(plant.measured(0.0))
        zad = loop.cycle(plant.measured(0.0), ())
        plant.command(0.0, zad)
        reason = None
        while not loop.finished:
            forces = []
            try:
                for _ in range(every):
                    forces.append(plant.force)
                    plant.step()
            except LimitViolation as exc:
                reason = self.fault = str(exc)
                break
            zad = loop.cycle(plant.measured(plant.t), forces)
            if not np.all(np.abs(loop.numerical.z - loop.z0) <= self.divergence_limit):
                reason = f"diverged: the numerical model left +-{self.divergence_limit:g} of its start"
                break
            plant.command(plant.t, zad)
        return loop.record, reason

    def run(self, trials: int, reference: MultiAxisReference | None = None,
            progress: Callable[[dict], None] | None = None,
            on_trial: Callable[[dict, MultiAxisRecord], None] | None = None) -> MultiAxisCampaign:
        if trials < 1:
            raise ValueError(f"a campaign needs at least 1 trial, got {trials}")
        t_wall = time.perf_counter()
        results: list[dict] = []
        steps = 0
        rec = self.loop.record
        for j in range(1, trials + 1):
            rec, reason = self.run_trial()
            steps += rec.steps_done
            if reason is None:
                learned = self.loop.learnable(rec) and self.scenario.ilc.enabled
                self.loop.end_trial()
            else:
                learned = False
                self.loop.abort_trial()
            result = trial_figures(j, rec, self.loop, learned, reason, reference)
            results.append(result)
            if on_trial is not None:
                on_trial(result, rec)
            if progress is not None:
                progress(result)
            if not result["stable"]:
                break
        mimo = self.loop.mimo
        return MultiAxisCampaign(self.scenario.name, self.scenario.axes, self.transfer, results, rec,
                                 steps * self.dt, time.perf_counter() - t_wall,
                                 any(not r["stable"] for r in results), self.fault, self.plant.limit_violations,
                                 None if mimo is None or mimo.loop is None else mimo.loop.summary(),
                                 self.scenario.ilc_coupling)


def run_multi_axis_campaign(scenario: MultiAxisScenario, transfer: TransferSettings, trials: int,
                            with_reference: bool = True, progress=None, on_trial=None) -> MultiAxisCampaign:
    reference = multi_axis_reference(scenario) if with_reference else None
    return MultiAxisExperiment(scenario, transfer).run(trials, reference, progress, on_trial)


def convergence(trials: list[dict]) -> dict[str, float]:
    """The first trial's error over the last's, per axis (how far the ILC brought it down)."""
    first, last = trials[0]["e_rms_rel_axes"], trials[-1]["e_rms_rel_axes"]
    return {a: (first[a] / last[a] if last[a] > 0 else math.inf) for a in first}
