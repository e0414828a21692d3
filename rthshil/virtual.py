"""The offline virtual RTHS experiment: the hybrid loop with a simulated transfer system.

Deterministic and faster than real time. Per 1 kHz step: the force sensor (ideal, F' = F)
samples the specimen, the actuator tracks the pre-delayed command, the specimen follows the
actuator; every 4th step the post-delayed actuator position is the measurement handed to
:class:`~rthshil.hybrid.HybridLoop`, whose command enters the pre-processing delay. Every
trial starts from the same initial state (the robot "returns to the start pose").
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .hybrid import HybridLoop, TrialRecord
from .reference import ReferenceSolution, reference_solution
from .scenario import Scenario
from .specimen import Specimen
from .transfer import Actuator, LimitViolation, TransportDelay, make_actuator


@dataclass(frozen=True)
class TransferSettings:
    """The simulated transfer system: delays on each side and the actuator."""

    pre_delay_s: float = 0.010
    post_delay_s: float = 0.010
    actuator: str = "second-order"
    actuator_options: dict = field(default_factory=dict)


@dataclass
class TrialSummary:
    trial: int
    e_rms_rel: float
    e_max_m: float
    npc_max_force_n: float
    npc_energy_j: float
    max_abs_deviation_m: float
    stable: bool
    e_rms_moving_down_m: float = float("nan")
    e_rms_moving_up_m: float = float("nan")

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class CampaignResult:
    scenario: str
    transfer: TransferSettings
    trials: list[TrialSummary]
    last: TrialRecord
    first: TrialRecord
    reference: ReferenceSolution | None
    simulated_s: float
    wall_s: float
    diverged: bool
    fault: str | None = None
    limit_violations: int = 0

    def fidelity(self) -> dict[str, float]:
        """The final trial against the reference: z'meas vs z_ref, F'ad vs F_ref (RMS)."""
        ref, rec = self.reference, self.last
        if ref is None:
            return {}
        every = round(rec.t_cycle[1] / (ref.t[1] - ref.t[0]))
        c = rec.cycles_done
        z_ref = ref.z[: c * every : every][:c]
        n = rec.steps_done
        return {
            "z_meas_vs_ref_rms_m": float(np.sqrt(np.mean((rec.z_meas[:c] - z_ref) ** 2))),
            "force_vs_ref_rms_n": float(np.sqrt(np.mean((rec.force_ad[:n] - ref.force[:n]) ** 2))),
        }

    def as_dict(self) -> dict:
        out = {
            "scenario": self.scenario,
            "actuator": self.transfer.actuator,
            "pre_delay_ms": self.transfer.pre_delay_s * 1e3,
            "post_delay_ms": self.transfer.post_delay_s * 1e3,
            "trials": [t.as_dict() for t in self.trials],
            "diverged": self.diverged,
            "fault": self.fault,
            "actuator_limit_violations": self.limit_violations,
            "simulated_s": self.simulated_s,
            "wall_s": self.wall_s,
        }
        out.update(self.fidelity())
        return out


class VirtualExperiment:
    """Runs trials of the hybrid loop against simulated delays, actuator and specimen."""

    def __init__(self, scenario: Scenario, transfer: TransferSettings, actuator: Actuator | None = None,
                 divergence_limit_m: float = 0.05):
        self.scenario = scenario
        self.transfer = transfer
        self.loop = HybridLoop(scenario)
        self.dt = scenario.solver.dt_s
        self.actuator = actuator or make_actuator(transfer.actuator, self.dt, **transfer.actuator_options)
        self.specimen = Specimen(scenario)
        self.pre = TransportDelay(transfer.pre_delay_s)
        self.post = TransportDelay(transfer.post_delay_s)
        self.divergence_limit = divergence_limit_m
        self.fault: str | None = None

    def run_trial(self) -> TrialRecord:
        sc, loop, act, spec = self.scenario, self.loop, self.actuator, self.specimen
        pre, post = self.pre, self.post
        dt, every = self.dt, sc.solver.command_every
        z0 = loop.z0
        act.reset(z0)
        spec.reset()
        pre.reset(z0)
        post.reset(z0)
        post.push(0.0, z0)
        loop.start_trial()
        forces = [0.0] * every
        limit = self.divergence_limit
        zad = loop.cycle(z0, ())
        pre.push(0.0, zad)
        step = 0
        for _ in range(sc.trial_cycles):
            try:
                for j in range(every):
                    forces[j] = spec.force  # ideal sensor, sampled at the step's start
                    step += 1
                    t = step * dt
                    act.step(dt, pre.value(t))
                    zp = act.position
                    spec.step(dt, zp, act.velocity)
                    post.push(t, zp)
            except LimitViolation as exc:  # the robot cannot go there: end the trial, say why
                self.fault = str(exc)
                break
            z_meas = post.value(t)
            zad = loop.cycle(z_meas, forces)
            pre.push(t, zad)
            if not abs(loop.numerical.z - z0) < limit:  # diverged (or NaN): stop the trial
                break
        return loop.end_trial()

    def run(self, trials: int, reference: ReferenceSolution | None = None,
            progress: Callable[[TrialSummary], None] | None = None) -> CampaignResult:
        t_wall = time.perf_counter()
        summaries: list[TrialSummary] = []
        first = last = None
        diverged = False
        steps = 0
        for j in range(1, trials + 1):
            rec = self.run_trial()
            steps += rec.steps_done
            first = first or rec
            last = rec
            s = summarize_trial(j, rec, self.loop.z0, self.dt, self.loop.cycles, self.fault is None)
            summaries.append(s)
            if progress:
                progress(s)
            if not s.stable:
                diverged = True
                break
        assert first is not None and last is not None
        return CampaignResult(
            self.scenario.name, self.transfer, summaries, last, first, reference,
            simulated_s=steps * self.dt,
            wall_s=time.perf_counter() - t_wall, diverged=diverged, fault=self.fault,
            limit_violations=getattr(self.actuator, "limit_violations", 0),
        )


def summarize_trial(trial: int, rec: TrialRecord, z0: float, dt: float, cycles: int, ok: bool = True) -> TrialSummary:
    """The per-trial figures that the virtual and the loopback experiments both report."""
    dev = float(np.max(np.abs(rec.z_cycle[: rec.cycles_done] - z0))) if rec.cycles_done else math.nan
    stable = ok and rec.cycles_done == cycles and math.isfinite(dev)
    down, up = rec.e_rms_by_direction()
    return TrialSummary(trial, rec.e_rms_rel(), rec.e_max(), rec.npc_max_force(), rec.npc_energy(dt), dev,
                        stable, down, up)


def print_progress(s: TrialSummary, stream=sys.stderr) -> None:
    print(
        f"trial {s.trial:3d}  e_rms_rel {s.e_rms_rel:.3e}  e_max {s.e_max_m:.2e} m  "
        f"NPC max {s.npc_max_force_n:.3f} N, {s.npc_energy_j:.2e} J" + ("" if s.stable else "  UNSTABLE"),
        file=stream, flush=True,
    )


def run_campaign(scenario: Scenario, transfer: TransferSettings, trials: int,
                 with_reference: bool = True, progress=None) -> CampaignResult:
    ref = reference_solution(scenario, method="LSODA", rtol=1e-8, atol=1e-10) if with_reference else None
    return VirtualExperiment(scenario, transfer).run(trials, ref, progress)
