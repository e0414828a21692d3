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
from ..control.trials import TrialDriver, TrialResult
from ..model.multireference import MultiAxisReference
from ..model.multiscenario import MultiAxisScenario
from ..model.refcache import cached_multi_axis_reference
from ..transfer.actuators import LimitViolation
from ..transfer.multiplant import MultiAxisPlant
from ..transfer.settings import TransferSettings


@dataclass
class MultiAxisCampaign:
    scenario: str
    axes: tuple[str, ...]
    transfer: TransferSettings
    trials: list[TrialResult]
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
                "ilc_coupling": self.ilc_coupling, "mimo": self.mimo, "trials": [t.as_dict() for t in self.trials],
                "diverged": self.diverged, "fault": self.fault, "actuator_limit_violations": self.limit_violations,
                "simulated_s": self.simulated_s, "wall_s": self.wall_s, **self.extra}


class MultiAxisExperiment:
    """Trials of the multi-axis loop against the simulated plant."""

    def __init__(self, scenario: MultiAxisScenario, transfer: TransferSettings, divergence_limit: float = 0.05):
        scenario = transfer.applied_to(scenario)  # a compensator's delay: this transfer system's round trip
        self.scenario = scenario
        self.transfer = transfer
        self.loop = MultiAxisLoop(scenario)
        self.dt = scenario.solver.dt_s
        self.plant = MultiAxisPlant(transfer, scenario, scenario.solver.command_every)
        self.divergence_limit = divergence_limit
        self.fault: str | None = None

    def run_trial(self, driver: TrialDriver) -> MultiAxisRecord:
        """The driver's next trial against the reset plant, from rest at the start."""
        plant, every = self.plant, self.scenario.solver.command_every
        plant.reset()
        zad = driver.cycle(plant.measured(0.0), ())
        plant.command(0.0, zad)
        forces: list[np.ndarray] = []
        while driver.phase == "trial":
            forces.clear()
            try:
                for _ in range(every):
                    forces.append(plant.force)
                    plant.step()
            except LimitViolation as exc:  # the actuator cannot go there: end the trial, say why
                self.fault = str(exc)
                driver.abort_trial(self.fault)
                break
            zad = driver.cycle(plant.measured(plant.t), forces)
            plant.command(plant.t, zad)
        assert isinstance(driver.last_record, MultiAxisRecord)
        return driver.last_record

    def run(self, trials: int, reference: MultiAxisReference | None = None,
            progress: Callable[[TrialResult], None] | None = None,
            on_trial: Callable[[TrialResult, MultiAxisRecord], None] | None = None) -> MultiAxisCampaign:
        t_wall = time.perf_counter()
        driver = TrialDriver(self.loop, trials, divergence_limit_m=self.divergence_limit, reference=reference)
        steps = 0
        rec = self.loop.record
        while not driver.finished:
            rec = self.run_trial(driver)
            steps += rec.steps_done
            result = driver.results[-1]
            if on_trial is not None:
                on_trial(result, rec)
            if progress is not None:
                progress(result)
            if not result.stable:
                break
        mimo = self.loop.mimo
        return MultiAxisCampaign(self.scenario.name, self.scenario.axes, self.transfer, list(driver.results), rec,
                                 steps * self.dt, time.perf_counter() - t_wall,
                                 any(not r.stable for r in driver.results), self.fault, self.plant.limit_violations,
                                 None if mimo is None or mimo.loop is None else mimo.loop.summary(),
                                 self.scenario.ilc_coupling, extra=ilc_decisions(self.loop))


def ilc_decisions(loop: MultiAxisLoop) -> dict:
    """``ilc.tuning = "auto"``: what each axis' tuner did, trial by trial."""
    if loop.tuners is None:
        return {}
    return {"ilc_decisions": {a: list(t.decisions) for a, t in zip(loop.axes, loop.tuners)}}


def run_multi_axis_campaign(scenario: MultiAxisScenario, transfer: TransferSettings, trials: int,
                            with_reference: bool = True, progress=None, on_trial=None) -> MultiAxisCampaign:
    reference = cached_multi_axis_reference(scenario) if with_reference else None
    return MultiAxisExperiment(scenario, transfer).run(trials, reference, progress, on_trial)


def convergence(trials: list[TrialResult]) -> dict[str, float]:
    """The first trial's error over the last's, per axis (how far the ILC brought it down)."""
    first, last = trials[0].e_rms_rel_axes, trials[-1].e_rms_rel_axes
    assert first is not None and last is not None
    return {a: (first[a] / last[a] if last[a] > 0 else math.inf) for a in first}
